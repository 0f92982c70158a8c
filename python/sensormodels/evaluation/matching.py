"""Scan matching scored against a log's reference poses: scan-to-scan relative errors
(Kuemmerle et al. 2009's relations between consecutive scans), scan-to-map from perturbed
starts, and laser odometry. Evaluation: the library never imports it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import count
from ..geometry import relative
from ..grid import OccupancyGrid
from ..matching import ScanMatcher, laser_odometry, match_scans, odometry_guess
from ..models import LikelihoodFieldModel, LikelihoodFieldParams
from ..scan import spread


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

    from ..icp import point_to_line
    from ..learning import require_poses

    reference = require_poses(log)
    scans = list(log)
    motion = log.odometry_motion() if log.odometry_end is not None else None
    chosen, _ = spread(np.arange(1, len(log)), None if pairs is None else count("pairs", pairs))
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
    rng: np.random.Generator | int | None = 0,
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

    from ..learning import require_poses

    reference = require_poses(log)
    model = LikelihoodFieldModel(
        grid, LikelihoodFieldParams(0.9, 0.1, sigma_hit, log.range_max, 1.0)
    )
    matcher = ScanMatcher(model)
    rng = np.random.default_rng(rng)
    chosen, _ = spread(np.arange(len(log)), None if scans is None else count("scans", scans))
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
    from ..learning import require_poses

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
