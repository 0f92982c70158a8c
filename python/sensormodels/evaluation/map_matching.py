"""Global localization with map matching as the sensor model ([PR] 6.5), along a corrected log:
the particle filter of :mod:`sensormodels.localization` driven by the raw odometry, each update
a local map of the last ``window`` scans (their odometry's relative motion, in the frame of the
newest), scored against the log's reference poses as :func:`.localization.score_trajectory`
scores the laser models.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..geometry import relative
from ..grid import OccupancyGrid
from ..localization import KLDSampling, MonteCarloLocalization
from ..models.map_matching import LocalMap, MapMatchingModel, MapMatchingParams
from ..models.motion_odometry import OdometryMotionModel
from ..scan import ScanLog
from .localization import score_trajectory


def run_map_matching(
    log: ScanLog,
    grid: OccupancyGrid,
    motion: OdometryMotionModel,
    *,
    particles: int = 10_000,
    rng: int = 0,
    window: int = 5,
    resolution: float = 0.1,
    max_cells: int = 500,
    tempering: float = 1.0,
    kld: KLDSampling | None = None,
    min_ess: float | None = 0.3,
    params: MapMatchingParams | None = None,
) -> tuple[dict[str, Any], np.ndarray]:
    """Global start over the free cells, then every scan of ``log`` (already the scans to use,
    e.g. the odd ones): predict by the odometry since the previous scan, update by the local
    map of the last ``window`` scans (``max_cells`` of its known cells, evenly spread)."""
    assert log.poses is not None and log.odometry_end is not None
    model = MapMatchingModel(grid, params)
    mcl = MonteCarloLocalization(
        grid,
        model,
        motion,
        particles,
        max_beams=max_cells,
        tempering=tempering,
        rng=rng,
        kld=kld,
        min_ess=min_ess,
    )
    mcl.initialize_global()
    odo = log.odometry_end
    estimates, seconds = [], 0.0
    for k in range(len(log)):
        start = time.perf_counter()
        if k > 0:
            mcl.predict(relative(odo[k - 1], odo[k]))
        first = max(0, k - window + 1)
        local = LocalMap.from_scans(log.select(slice(first, k + 1)), odo[first : k + 1], resolution)
        mcl.update(local)
        seconds += time.perf_counter() - start
        estimates.append(mcl.estimate()[0])
    est = np.array(estimates)
    return score_trajectory(est, log.poses) | {"ms_per_update": 1e3 * seconds / len(log)}, est
