"""Scan matching on the likelihood field: "extract likelihood field from scan and use it to match
different scan" (lecture, "Scan Matching").

- :class:`ScanMatcher` (scan-to-map): a correlative search over a window of poses (Olson 2009)
  with branch and bound on a stack of max-pooled fields, exactly the pose the exhaustive search
  at full resolution finds (Olson 2015; Cartographer's fast correlative matcher; of candidates
  that tie, the one nearest the guess), a covariance from the score distribution around it,
  then Gauss-Newton refinement on the interpolated field (Hector SLAM's method, anchored at the
  search's pose with the weight of one end point) with a covariance from its Hessian; in the
  Rust core.
- :func:`match_scans` (scan-to-scan): the same on a likelihood field built from a reference
  scan's end points (a local grid).
- :func:`laser_odometry`: sequential scan-to-scan matching over a log, optionally guided by the
  log's odometry.
- :func:`local_map_odometry`: laser odometry on a local map, the last keyframes' field in the
  world frame (:data:`KEYFRAMES`).

Scoring the matches against a log's reference poses is evaluation
(:mod:`sensormodels.evaluation.matching`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_pose, of_type, positive, real
from .errors import InvalidArgumentError
from .geometry import compose, relative
from .grid import OccupancyGrid
from .models.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .scan import BeamClass, LaserScan, ScanLog, robot_end_points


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
    return _angular_step(resolution, _readings(scan)[1])


def _angular_step(resolution: float, ranges: np.ndarray) -> float:
    """:func:`angular_step` from the scan's valid ``ranges``."""
    far = float(ranges.max()) if ranges.size else 1.0
    far = max(far, resolution)
    return float(np.arccos(1 - resolution**2 / (2 * far**2)))


def _readings(scan: LaserScan) -> tuple[np.ndarray, np.ndarray]:
    """The angles and ranges of ``scan``'s valid readings, contiguous, as the core takes them."""
    valid = scan.classify() == BeamClass.VALID
    return np.ascontiguousarray(scan.angles[valid]), np.ascontiguousarray(scan.ranges[valid])


class ScanMatcher:
    """Scan-to-map matching on ``model``'s field (its max-pooled stack built once, ``depth``
    levels: a search window up to 2^(depth - 1) cells wide per branch)."""

    def __init__(self, model: LikelihoodFieldModel, depth: int = 7) -> None:
        if not isinstance(model, LikelihoodFieldModel):
            raise InvalidArgumentError(
                f"model: expected a LikelihoodFieldModel, got {type(model).__name__}"
            )
        model.require_constant("ScanMatcher")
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
        angles, ranges = _readings(scan)
        res = self.model.grid.resolution
        delta = _angular_step(res, ranges) if step is None else float(step)
        return _result(
            self._core.match_scan(
                angles,
                ranges,
                list(as_pose("guess", guess)),
                list(as_pose("sensor_pose", sensor_pose)),
                [float(linear), float(angular), delta],
                30 if refine else 0,
                bool(exhaustive),
            )
        )


def _result(found: tuple) -> MatchResult:
    """The core's (coarse pose, score, its covariance, refined pose, its covariance,
    Gauss-Newton steps, candidates scored)."""
    coarse, score, cov, fine, fine_cov, steps, scored = found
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
    return points_grid(joined_points(scan, sensor_pose, resolution, join), resolution, margin)


def joined_points(
    scan: LaserScan,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    resolution: float = 0.02,
    join: float = 0.1,
) -> np.ndarray:
    """``scan``'s valid end points in its robot frame and, every half ``resolution``, the
    lines joining consecutive ones (see :func:`local_grid`), ``(P, 2)``."""
    step = positive("resolution", resolution) / 2
    end_points = _end_points(scan, sensor_pose)
    if end_points[1].size == 0:
        raise InvalidArgumentError("scan: no valid end points to build a reference grid from")
    # In the core (its local_grid module): in NumPy the joins were a sixth of a match's time.
    return _core.joined_points(*end_points, float(join), step)


def joins(
    scan: LaserScan, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0), join: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """``scan``'s valid end points in its robot frame ``(P, 2)``, and each k whose end point is
    joined to the one before it (the rule of :func:`local_grid`)."""
    end_points = _end_points(scan, sensor_pose)
    return end_points[0], _core.joins(*end_points, float(join))


def _end_points(
    scan: LaserScan, sensor_pose: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The core's view of a scan for its joins: the valid end points (robot frame), their beams,
    their readings, and the angle increment."""
    pts, beams = robot_end_points(scan, sensor_pose)
    return (
        np.ascontiguousarray(pts),
        beams.astype(np.int64),
        np.ascontiguousarray(scan.ranges[beams]),
        float(scan.angle_increment),
    )


def points_grid(points: np.ndarray, resolution: float, margin: float) -> OccupancyGrid:
    """A grid whose occupied cells hold ``points`` (``(P, 2)``, metres), free elsewhere,
    ``margin`` m around them (the grid :func:`match_scans` matches on, built there in the
    core)."""
    low = points.min(axis=0) - margin
    size = np.ceil((points.max(axis=0) + margin - low) / resolution).astype(int)
    data = np.zeros((size[1], size[0]), dtype=np.int8)
    cells = np.floor((points - low) / resolution).astype(int)
    data[cells[:, 1], cells[:, 0]] = 100
    return OccupancyGrid(data, resolution, (float(low[0]), float(low[1]), 0.0))


#: Scan-to-scan matching's reach (m): readings beyond it are left out. Far end points are few
#: (on the project's logs under 1 % beyond 20 m; 3 % on ACES, a 50 m laser) and each costs grid
#: cells in proportion to its range squared: without a reach a 50 m laser's local grid held up
#: to 6.2 M cells (1.2 s a pair) against Intel's 0.3 M. At 20 m the median and p95 errors on
#: the four logs are those without a reach (within 0.3 mm and 3 mm); at 10-15 m the p95 grows
#: on ACES and CSAIL (benchmarks/results/long_range.md).
MATCH_RANGE = 20.0


def within(scan: LaserScan, reach: float) -> LaserScan:
    """``scan`` with its readings at ``reach`` or beyond read as max-range readings (its
    range_max lowered to it), which matching and the field skip."""
    return replace(scan, range_max=min(scan.range_max, reach))


def match_scans(
    reference: LaserScan,
    scan: LaserScan,
    guess: npt.ArrayLike = (0.0, 0.0, 0.0),
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    resolution: float = 0.02,
    sigma_hit: float = 0.03,
    linear: float = 0.3,
    angular: float = np.radians(15),
    max_range: float | None = MATCH_RANGE,
) -> MatchResult:
    """Scan-to-scan: the pose of ``scan``'s robot frame in ``reference``'s, from a likelihood
    field on the reference's end points (:func:`local_grid`, sigma_hit ``sigma_hit``), searched
    around ``guess`` (for instance the odometry's relative motion). Readings of either scan at
    ``max_range`` or beyond are left out (None: every reading), so that the local grid and the
    work of a pair do not grow with the laser's range (:data:`MATCH_RANGE`). For a laser whose
    noise is small against the spacing of its end points, refine the pose on the two scans'
    polylines (:func:`sensormodels.icp.point_to_polyline`): on simulated scans of 1 cm noise it
    comes nearer the noise bound (docs/matcher_bound.md)."""
    of_type("reference", reference, LaserScan, "a LaserScan")
    of_type("scan", scan, LaserScan, "a LaserScan")
    if max_range is not None:
        reference, scan = (within(s, positive("max_range", max_range)) for s in (reference, scan))
    points = joined_points(reference, sensor_pose, resolution, join=0.1)
    params = LikelihoodFieldParams(
        0.95, 0.05, sigma_hit, max(reference.range_max, scan.range_max), 0.5
    )
    return _match_on_points(points, scan, guess, sensor_pose, params, resolution, linear, angular)


def _match_on_points(
    points: np.ndarray,
    scan: LaserScan,
    guess: npt.ArrayLike,
    sensor_pose: npt.ArrayLike,
    params: LikelihoodFieldParams,
    resolution: float,
    linear: float,
    angular: float,
) -> MatchResult:
    """``scan`` matched around ``guess`` on the field ``params`` of :func:`points_grid`'s grid
    on ``points`` (the margin :func:`match_scans` gives it), as :class:`ScanMatcher` matches
    on that grid's model (the same pose, to the bit), built and searched in one call of the
    core: the grid, the model and the matcher's objects were more than half of a match's
    time."""
    angles, ranges = _readings(scan)
    found = _core.match_on_points(
        np.ascontiguousarray(points, dtype=float),
        float(resolution),
        max(1.0, 2 * linear),
        params.core,
        search_depth(linear, resolution),
        angles,
        ranges,
        list(as_pose("guess", guess)),
        list(as_pose("sensor_pose", sensor_pose)),
        [float(linear), float(angular), _angular_step(resolution, ranges)],
        30,
    )
    return _result(found)


def search_depth(linear: float, resolution: float) -> int:
    """Levels of the max-pooled stack whose widest branch spans a +-``linear`` m window of
    ``resolution`` m cells (at most 8)."""
    linear = real("window linear", linear)
    if not (np.isfinite(linear) and linear >= 0):
        raise InvalidArgumentError(f"window linear: {linear}; expected a half-width >= 0")
    return min(max(1, int(np.ceil(np.log2(2 * linear / resolution + 1))) + 1), 8)


def odometry_guess(motion: np.ndarray | None, k: int | np.integer) -> np.ndarray:
    """The raw odometry motion into scan ``k`` as a matching guess; no motion where the log has
    no odometry or this step's is missing."""
    if motion is not None and np.isfinite(motion[k]).all():
        return np.asarray(motion[k], dtype=float)
    return np.zeros(3)


def laser_odometry(
    log: ScanLog,
    guess: str | None = "odometry",
    progress: Any = None,
    **options: Any,
) -> tuple[np.ndarray, list[MatchResult]]:
    """Sequential scan-to-scan matching over a log: each scan matched against the previous one
    (``guess="odometry"``: searched around the raw odometry motion, else around no motion),
    the relative poses chained from the first reference pose (the log's first pose if it has
    one, else the origin). Returns the (M, 3) trajectory and the per-pair results."""
    scans = list(log)
    motion = log.odometry_motion() if guess == "odometry" else None
    if guess not in ("odometry", None):
        raise InvalidArgumentError(f"guess: {guess!r}; expected 'odometry' or None")
    start = log.poses[0] if log.poses is not None else np.zeros(3)
    poses = [np.asarray(start, dtype=float)]
    results = []
    for k in range(1, len(scans)):
        around = odometry_guess(motion, k)
        r = match_scans(scans[k - 1], scans[k], around, log.sensor_pose, **options)
        results.append(r)
        poses.append(compose(poses[-1], r.pose))
        if progress is not None:
            progress(k, len(scans) - 1)
    return np.array(poses), results


#: Laser odometry's local map (:func:`local_map_odometry`): the last 30 keyframes, a scan
#: becoming one 0.5 m or 20 degrees from the last. Matched to a map of the last few scans the
#: chained heading drifts (a scan is pulled towards scans taken from nearly its own pose:
#: docs/laser_odometry.md); over the raw benchmark logs' relations the mean error fell from
#: 0.36 / 0.87 m (Intel / FR079, the last 10 scans) to 0.09 / 0.06 m here, and on the ACES
#: and CSAIL logs, not looked at when choosing, from 0.39 / 0.19 m to 0.31 / 0.13 m.
KEYFRAMES = (30, 0.5, float(np.radians(20)))


def local_map_odometry(
    log: ScanLog,
    keyframes: int = KEYFRAMES[0],
    progress: Any = None,
    resolution: float = 0.02,
    sigma_hit: float = 0.03,
    linear: float = 0.3,
    angular: float = np.radians(15),
    keyframe_distance: float = KEYFRAMES[1],
    keyframe_angle: float = KEYFRAMES[2],
) -> np.ndarray:
    """Laser odometry on a local map (the local SLAM of Hector and Cartographer, without their
    maps' probabilities): each scan matched, around the raw odometry motion from the last
    scan's pose, against a likelihood field on the joined end points of the last
    ``keyframes`` keyframes, each placed at its estimated pose, in the world frame. The first
    scan is a keyframe, and so is each scan whose pose is ``keyframe_distance`` m or
    ``keyframe_angle`` rad or more from the last keyframe's (0 and 0: every scan; with
    ``keyframes=1`` that is scan to scan, :func:`laser_odometry` but for the grid's axes). The
    field is built when a keyframe comes, not every scan. Readings beyond :data:`MATCH_RANGE`
    are left out. Returns the (M, 3) trajectory from the log's first pose (or the origin)."""
    if not (isinstance(keyframes, int | np.integer) and keyframes >= 1):
        raise InvalidArgumentError(f"keyframes: {keyframes!r}; expected an integer >= 1")
    spacing = (real("keyframe_distance", keyframe_distance), real("keyframe_angle", keyframe_angle))
    if not all(np.isfinite(v) and v >= 0 for v in spacing):
        raise InvalidArgumentError(
            f"keyframe_distance, keyframe_angle: {spacing}; expected finite numbers >= 0"
        )
    scans = [within(s, MATCH_RANGE) for s in log]
    motion = log.odometry_motion() if log.odometry_end is not None else None
    poses = [np.asarray(log.poses[0] if log.poses is not None else np.zeros(3), dtype=float)]
    params = LikelihoodFieldParams(0.95, 0.05, sigma_hit, scans[0].range_max, 0.5)
    local = _LocalMap(keyframes, *spacing, params, resolution, linear)
    local.offer(poses[0], _joined(scans[0], log, resolution))
    mount = list(as_pose("sensor_pose", log.sensor_pose))  # checked once, not every scan
    for k in range(1, len(scans)):
        guess = compose(poses[-1], odometry_guess(motion, k))
        pose = local.match(scans[k], guess, mount, angular)
        poses.append(pose)
        if local.wants(pose):
            local.offer(pose, _joined(scans[k], log, resolution))
        if progress is not None:
            progress(k, len(scans) - 1)
    return np.array(poses)


class _LocalMap:
    """The keyframes of :func:`local_map_odometry` and the matcher on their field, in the world
    frame (made anew when a keyframe comes or goes)."""

    def __init__(
        self,
        keep: int,
        distance: float,
        angle: float,
        params: LikelihoodFieldParams,
        resolution: float,
        linear: float,
    ) -> None:
        self.keep, self.distance, self.angle = keep, distance, angle
        self.params, self.resolution, self.linear = params, resolution, linear
        self.frames: list[tuple[np.ndarray, np.ndarray]] = []  # (pose, world points)
        self.matcher: _core.ScanMatcher | None = None  # None: no point seen yet

    def wants(self, pose: np.ndarray) -> bool:
        """Whether a scan at ``pose`` is far enough from the last keyframe to be one (any scan
        while the map holds no point)."""
        d = relative(self.frames[-1][0], pose)
        far = np.hypot(d[0], d[1]) >= self.distance or abs(d[2]) >= self.angle
        return bool(far or self.matcher is None)

    def offer(self, pose: np.ndarray, points: np.ndarray) -> None:
        """A keyframe at ``pose`` with its joined end points in its robot frame."""
        self.frames = [*self.frames, (pose, _moved(points, pose))][-self.keep :]
        world = np.concatenate([p for _, p in self.frames])
        if len(world) == 0:
            self.matcher = None
            return
        # match_scans' grid: its margin and stack depth for the same window.
        field = _core.field_on_points(
            world, self.resolution, max(1.0, 2 * self.linear), self.params.core
        )
        self.matcher = _core.ScanMatcher(field, search_depth(self.linear, self.resolution))

    def match(
        self, scan: LaserScan, guess: np.ndarray, sensor_pose: list[float], angular: float
    ) -> np.ndarray:
        """``scan``'s world pose matched around ``guess`` (the guess itself on an empty map or
        for a scan without a valid reading); ``sensor_pose`` checked, as the core takes it."""
        angles, ranges = _readings(scan)
        if self.matcher is None or ranges.size == 0:
            return guess
        window = [float(self.linear), float(angular), _angular_step(self.resolution, ranges)]
        found = self.matcher.match_scan(
            angles, ranges, list(guess), sensor_pose, window, 30,
            False,
        )  # fmt: skip
        return np.array(found[3])


def _joined(scan: LaserScan, log: ScanLog, resolution: float) -> np.ndarray:
    """``scan``'s joined end points in its robot frame (none without a valid reading)."""
    try:
        return joined_points(scan, log.sensor_pose, resolution)
    except InvalidArgumentError:
        return np.zeros((0, 2))


def _moved(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``points`` of a frame at ``pose`` in the frame ``pose`` is given in."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return points @ np.array([[c, s], [-s, c]]) + pose[:2]


#: Scan matching's search window (m, rad) between scans where there is no odometry to guess from.
NO_GUESS_WINDOW = {"linear": 1.2, "angular": float(np.radians(40))}


def with_laser_odometry(log: ScanLog, progress: Any = None) -> ScanLog:
    """``log`` with its odometry replaced by laser odometry (:func:`laser_odometry`, searched
    around the log's odometry where it has some, else around no motion): the motion source for
    a log whose odometry is absent (:meth:`ScanLog.odometry_status`)."""
    if log.odometry_status() == "present":
        trajectory, _ = laser_odometry(log, "odometry", progress)
    else:
        # No guess: the search must span a whole step (the corrected logs' are up to 1 m and
        # 0.6 rad; searched +-0.3 m / 15 deg the first 40 Intel pairs were off 0.45 m median,
        # +-1.2 m / 40 deg 2.2 cm).
        trajectory, _ = laser_odometry(log, None, progress, **NO_GUESS_WINDOW)
    start = np.vstack([np.full((1, 3), np.nan), trajectory[:-1]])
    return replace(log, odometry_start=start, odometry_end=trajectory)


#: The refinement's correlative search window (m, rad) around the particles' mean before
#: Gauss-Newton: +-0.2 m slid along a corridor where the cloud is long (0.26-0.4 m off on the
#: Intel log's last scans); without a search, a tracked cloud 13 cm off stayed 13 cm off.
REFINE = (0.1, 0.05)


def refiner(grid: OccupancyGrid, max_range: float) -> ScanMatcher:
    """The scan matcher that refines a filter's estimate ([PR]'s mean of the particles) to the
    likelihood field's mode near it (correlative search in :data:`REFINE`, then Gauss-Newton),
    on a field of sigma 0.05 m."""
    return ScanMatcher(
        LikelihoodFieldModel(grid, LikelihoodFieldParams(0.9, 0.1, 0.05, max_range, 1.0))
    )


def refined(
    matcher: ScanMatcher, scan: LaserScan, mean: np.ndarray, sensor_pose: np.ndarray
) -> np.ndarray:
    """The particles' mean moved to the likelihood field's mode near it."""
    return matcher.match(scan, mean, sensor_pose, REFINE[0], REFINE[1]).pose
