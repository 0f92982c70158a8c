"""nav2 mode (:mod:`sensormodels.nav2.filter`) on a log with reference poses, scored against
them."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..grid import OccupancyGrid
from ..learning import require_poses
from ..nav2.filter import follow
from ..scan import ScanLog
from .localization import score_trajectory


def run_nav2(
    log: ScanLog,
    grid: OccupancyGrid,
    doc: dict[str, Any],
    rng: int = 0,
    global_start: bool = False,
) -> tuple[dict[str, Any], np.ndarray]:
    """nav2 mode along ``log`` with the parameters ``doc``: the scores of
    :func:`~.localization.score_trajectory` at the scans where the filter updated, the number of
    estimate jumps (a step more than 1 m off the reference's), the particle count, and the
    (K, 3) estimates; a tracking start is around the first reference pose."""
    reference = require_poses(log)
    scans, est, counts = follow(log, grid, doc, None if global_start else reference[0], rng)
    ref = reference[scans]
    step = np.hypot(*(np.diff(est[:, :2], axis=0) - np.diff(ref[:, :2], axis=0)).T)
    return score_trajectory(est, ref) | {
        "updates": len(est),
        "jumps": int((step > 1.0).sum()),
        "particles_median": float(np.median(counts)),
    }, est
