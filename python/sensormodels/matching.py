"""Scan matching on the likelihood field: "extract likelihood field from scan and use it to match
different scan" (lecture, "Scan Matching").

- :class:`ScanMatcher` (scan-to-map): a correlative search over a window of poses (Olson 2009)
  with branch and bound on a stack of max-pooled fields, exactly the pose the exhaustive search
  at full resolution finds (Olson 2015; Cartographer's fast correlative matcher), a covariance
  from the score distribution around it, then Gauss-Newton refinement on the interpolated field
  (Hector SLAM's method) with a covariance from its Hessian; in the Rust core.
- :func:`match_scans` (scan-to-scan): the same on a likelihood field built from a reference
  scan's end points (a local grid).
- :func:`laser_odometry`: sequential scan-to-scan matching over a log, optionally seeded by the
  log's odometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_pose, positive
from .errors import InvalidArgumentError
from .geometry import compose, relative
from .grid import OccupancyGrid
from .models.likelihood_field import LikelihoodFieldModel
from .scan import BeamClass, LaserScan, robot_end_points


@dataclass(frozen=True)
class MatchResult:
    """A matched robot pose and what the search and the refinement say about it."""

    pose: np.ndarray
    """Refined robot pose (x, y, theta)."""
    covariance: np.ndarray
    """(3, 3) covariance of the refined pose (Gauss-Newton's Hessian, residual-scaled)."""
    score: float
    """Sum of log p of the correlative pose's end points (nearest cell)."""
    correlative_pose: np.ndarray
    """The best pose of the window, before refinement."""
    correlative_covariance: np.ndarray
    """(3, 3) covariance from the score distribution around it."""
    candidates: int
    """Candidate poses scored, at any level of the search."""
    iterations: int
    """Gauss-Newton steps."""


def angular_step(resolution: float, scan: LaserScan) -> float:
    """Cartographer's angle between candidates: the rotation that moves the scan's farthest
    valid end point by one cell, acos(1 - r^2 / (2 d^2))."""
    valid = scan.ranges[scan.classify() == BeamClass.VALID]
    far = float(valid.max()) if valid.size else 1.0
    far = max(far, resolution)
    return float(np.arccos(1 - resolution**2 / (2 * far**2)))


class ScanMatcher:
    """Scan-to-map matching on ``model``'s field (its max-pooled stack built once, ``depth``
    levels: a search window up to 2^(depth - 1) cells wide per branch)."""

    def __init__(self, model: LikelihoodFieldModel, depth: int = 7) -> None:
        if not isinstance(model, LikelihoodFieldModel):
            raise InvalidArgumentError(
                f"model: expected a LikelihoodFieldModel, got {type(model).__name__}"
            )
        self.model = model
        self._core = _core.ScanMatcher(model._core, int(depth))

    def match(
        self,
        scan: LaserScan,
        guess: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        linear: float = 0.5,
        angular: float = np.radians(20),
        step: float | None = None,
        refine: bool = True,
        exhaustive: bool = False,
    ) -> MatchResult:
        """Match ``scan`` around robot pose ``guess``: translations within +-``linear`` m in
        whole cells, rotations within +-``angular`` rad every ``step`` (default
        :func:`angular_step`); then refine. ``exhaustive`` scores every candidate instead of
        branch and bound (the same answer, slower: for checking)."""
        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        res = self.model.grid.resolution
        delta = angular_step(res, scan) if step is None else float(step)
        valid = scan.classify() == BeamClass.VALID
        coarse, score, cov, fine, fine_cov, steps, scored = self._core.match_scan(
            np.ascontiguousarray(scan.angles[valid]),
            np.ascontiguousarray(scan.ranges[valid]),
            list(as_pose("guess", guess)),
            list(as_pose("sensor_pose", sensor_pose)),
            [float(linear), float(angular), delta],
            30 if refine else 0,
            bool(exhaustive),
        )
        return MatchResult(
            np.asarray(fine),
            np.asarray(fine_cov),
            float(score),
            np.asarray(coarse),
            np.asarray(cov),
            int(scored),
            int(steps),
        )


def local_grid(
    scan: LaserScan,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    resolution: float = 0.02,
    margin: float = 1.0,
    join: float = 0.1,
) -> OccupancyGrid:
    """A grid in the scan's robot frame whose occupied cells are the cells of its valid end
    points (everything else free), ``margin`` m around them. Consecutive end points closer than
    ``join`` m plus three beam spacings at their range are joined by a line of occupied cells:
    a wall seen at a distance is sampled every range x angle_increment, and without the joins
    the field would have a pit at every sample and a ridge between them, pulling end points
    along the wall instead of onto it."""
    positive("resolution", resolution)
    pts, beams = robot_end_points(scan, sensor_pose)
    if beams.size == 0:
        raise InvalidArgumentError("scan: no valid end points to build a reference grid from")
    segments = [pts]
    if len(pts) > 1:
        a, b = pts[:-1], pts[1:]
        gap = np.hypot(*(b - a).T)
        near = gap <= join + 3 * np.abs(scan.angle_increment) * scan.ranges[beams][:-1]
        near &= np.diff(beams) == 1
        steps = np.ceil(gap[near] / (resolution / 2)).astype(int)
        for p, q, n in zip(a[near], b[near], steps, strict=True):
            t = np.linspace(0.0, 1.0, n + 1)[:, None]
            segments.append(p + t * (q - p))
    cells_xy = np.concatenate(segments)
    low = pts.min(axis=0) - margin
    size = np.ceil((pts.max(axis=0) + margin - low) / resolution).astype(int)
    data = np.zeros((size[1], size[0]), dtype=np.int8)
    cells = np.floor((cells_xy - low) / resolution).astype(int)
    data[cells[:, 1], cells[:, 0]] = 100
    return OccupancyGrid(data, resolution, (float(low[0]), float(low[1]), 0.0))


def match_scans(
    reference: LaserScan,
    scan: LaserScan,
    guess: npt.ArrayLike = (0.0, 0.0, 0.0),
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    resolution: float = 0.02,
    sigma_hit: float = 0.03,
    linear: float = 0.3,
    angular: float = np.radians(15),
) -> MatchResult:
    """Scan-to-scan: the pose of ``scan``'s robot frame in ``reference``'s, from a likelihood
    field on the reference's end points (:func:`local_grid`, sigma_hit ``sigma_hit``), searched
    around ``guess`` (for instance the odometry's relative motion)."""
    grid = local_grid(reference, sensor_pose, resolution, margin=max(1.0, 2 * linear))
    model = LikelihoodFieldModel(
        grid, 0.95, 0.05, sigma_hit, max(reference.range_max, scan.range_max), 0.5
    )
    depth = max(1, int(np.ceil(np.log2(2 * linear / resolution + 1))) + 1)
    matcher = ScanMatcher(model, depth=min(depth, 8))
    return matcher.match(scan, guess, sensor_pose, linear=linear, angular=angular)


def odometry_guess(motion: np.ndarray | None, k: int | np.integer) -> np.ndarray:
    """The raw odometry motion into scan ``k`` as a matching guess; no motion where the log has
    no odometry or this step's is missing."""
    if motion is not None and np.isfinite(motion[k]).all():
        return np.asarray(motion[k], dtype=float)
    return np.zeros(3)


def laser_odometry(
    log: Any,
    seed: str | None = "odometry",
    progress: Any = None,
    **options: Any,
) -> tuple[np.ndarray, list[MatchResult]]:
    """Sequential scan-to-scan matching over a log: each scan matched against the previous one
    (``seed="odometry"``: searched around the raw odometry motion, else around no motion),
    the relative poses chained from the first reference pose (the log's first pose if it has
    one, else the origin). Returns the (M, 3) trajectory and the per-pair results."""
    scans = list(log)
    motion = log.odometry_motion() if seed == "odometry" else None
    if seed not in ("odometry", None):
        raise InvalidArgumentError(f"seed: {seed!r}; expected 'odometry' or None")
    start = log.poses[0] if log.poses is not None else np.zeros(3)
    poses = [np.asarray(start, dtype=float)]
    results = []
    for k in range(1, len(scans)):
        guess = odometry_guess(motion, k)
        r = match_scans(scans[k - 1], scans[k], guess, log.sensor_pose, **options)
        results.append(r)
        poses.append(compose(poses[-1], r.pose))
        if progress is not None:
            progress(k, len(scans) - 1)
    return np.array(poses), results


def relative_errors(
    estimate: np.ndarray, reference: np.ndarray, pairs: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and absolute rotation (rad) errors of relative poses, Kümmerle et al.
    2009: for each pair (i, j) (default consecutive), the estimated relation
    estimate_i^-1 estimate_j against the reference's."""
    n = len(reference)
    ij = np.column_stack([np.arange(n - 1), np.arange(1, n)]) if pairs is None else pairs
    est = relative(estimate[ij[:, 0]], estimate[ij[:, 1]])
    ref = relative(reference[ij[:, 0]], reference[ij[:, 1]])
    err = relative(ref, est)
    return np.hypot(err[:, 0], err[:, 1]), np.abs(err[:, 2])


def _stats(values: np.ndarray) -> dict[str, float]:
    return {
        "median": float(np.median(values)),
        "mean": float(np.mean(values)),
        "p95": float(np.percentile(values, 95)),
    }


def evaluate_scan_to_scan(
    log: Any,
    pairs: int | None = None,
    progress: Any = None,
    keep_poses: bool = False,
    **options: Any,
) -> dict[str, Any]:
    """Scan-to-scan on consecutive pairs of a log with reference poses, each searched around
    the raw odometry motion (no motion where the log has none), scored against the reference's
    relative pose; ``pairs`` evenly spread pairs (default all). Also point-to-line ICP
    (:mod:`sensormodels.icp`) on the same pairs, side by side. ``keep_poses`` adds the (P, 3)
    relative poses: ``reference_motion``, ``found`` and ``icp_found``."""
    import time

    from .icp import point_to_line
    from .learning import require_poses

    reference = require_poses(log)
    scans = list(log)
    motion = log.odometry_motion() if log.odometry_end is not None else None
    chosen = np.arange(1, len(log))
    if pairs is not None and pairs < chosen.size:
        chosen = chosen[np.linspace(0, chosen.size - 1, int(pairs)).round().astype(int)]
    found, baseline, seconds = [], [], 0.0
    for n, k in enumerate(chosen):
        guess = odometry_guess(motion, k)
        start = time.perf_counter()
        found.append(match_scans(scans[k - 1], scans[k], guess, log.sensor_pose, **options).pose)
        seconds += time.perf_counter() - start
        baseline.append(point_to_line(scans[k - 1], scans[k], guess, log.sensor_pose))
        if progress is not None:
            progress(n + 1, chosen.size)
    truth = relative(reference[chosen - 1], reference[chosen])
    out: dict[str, Any] = {"pairs": int(chosen.size)}
    for name, est in (("", np.array(found)), ("icp_", np.array(baseline))):
        err = relative(truth, est)
        out[f"{name}translation_error_m"] = _stats(np.hypot(err[:, 0], err[:, 1]))
        out[f"{name}rotation_error_rad"] = _stats(np.abs(err[:, 2]))
    out["ms_per_scan"] = 1e3 * seconds / max(chosen.size, 1)
    if keep_poses:
        out |= {
            "reference_motion": truth,
            "found": np.array(found),
            "icp_found": np.array(baseline),
        }
    return out


def evaluate_scan_to_map(
    log: Any,
    grid: OccupancyGrid,
    perturb: tuple[float, float] = (0.3, np.radians(10)),
    scans: int | None = 200,
    seed: int = 0,
    sigma_hit: float = 0.05,
    progress: Any = None,
) -> dict[str, Any]:
    """Scan-to-map from each chosen scan's reference pose moved by exactly ``perturb`` (metres
    in a random direction, radians with a random sign), in a window 1.5 times as wide (at least
    0.5 m and 20 deg); scored against the reference pose: the errors and the fraction that
    converged to within 2 cm. To tell the basin of convergence from the reference's own
    accuracy, each scan is also matched from its reference pose unperturbed: how far that match
    lands from the reference (``from_reference_m``), and the fraction of perturbed matches
    within 2 cm of it (``agrees_with_from_reference_2cm``)."""
    import time

    from .learning import require_poses

    reference = require_poses(log)
    model = LikelihoodFieldModel(grid, 0.9, 0.1, sigma_hit, log.range_max, 1.0)
    matcher = ScanMatcher(model)
    rng = np.random.default_rng(seed)
    chosen = np.arange(len(log))
    if scans is not None and scans < chosen.size:
        chosen = chosen[np.linspace(0, chosen.size - 1, int(scans)).round().astype(int)]
    linear, angular = max(0.5, 1.5 * perturb[0]), max(np.radians(20), 1.5 * perturb[1])
    found, unperturbed, seconds = [], [], 0.0
    for n, k in enumerate(chosen):
        direction = rng.uniform(-np.pi, np.pi)
        turn = perturb[1] * rng.choice([-1.0, 1.0])
        offset = np.array([perturb[0] * np.cos(direction), perturb[0] * np.sin(direction), turn])
        start = time.perf_counter()
        r = matcher.match(log.scan(k), reference[k] + offset, log.sensor_pose, linear, angular)
        seconds += time.perf_counter() - start
        found.append(r.pose)
        unperturbed.append(
            matcher.match(log.scan(k), reference[k], log.sensor_pose, linear, angular).pose
        )
        if progress is not None:
            progress(n + 1, chosen.size)
    err = relative(reference[chosen], np.array(found))
    translation = np.hypot(err[:, 0], err[:, 1])
    floor = relative(reference[chosen], np.array(unperturbed))
    basin = relative(np.array(unperturbed), np.array(found))
    return {
        "scans": int(chosen.size),
        "translation_error_m": _stats(translation),
        "rotation_error_rad": _stats(np.abs(err[:, 2])),
        "converged_within_2cm": float(np.mean(translation <= 0.02)),
        "from_reference_m": _stats(np.hypot(floor[:, 0], floor[:, 1])),
        "agrees_with_from_reference_2cm": float(
            np.mean(np.hypot(basin[:, 0], basin[:, 1]) <= 0.02)
        ),
        "ms_per_scan": 1e3 * seconds / max(chosen.size, 1),
    }


def evaluate_odometry(log: Any, progress: Any = None, **options: Any) -> dict[str, Any]:
    """Laser odometry over the whole log, scored by the relation error of Kümmerle et al. 2009
    with relations from the reference poses between scans 1 and 10 apart."""
    from .learning import require_poses

    reference = require_poses(log)
    poses, _ = laser_odometry(log, progress=progress, **options)
    out: dict[str, Any] = {"scans": len(log)}
    for gap in (1, 10):
        i = np.arange(len(log) - gap)
        t, r = relative_errors(poses, reference, np.column_stack([i, i + gap]))
        out[f"relation_error_{gap}"] = {
            "translation_rms_m": float(np.sqrt(np.mean(t**2))),
            "rotation_rms_rad": float(np.sqrt(np.mean(r**2))),
        }
    return out
