"""The library's particle filter in nav2 mode: what a nav2_amcl node would do with a parameter
file, along a log.

nav2 mode is :class:`~sensormodels.localization.MonteCarloLocalization` configured as nav2_amcl
runs: nav2's laser scoring (:class:`~sensormodels.nav2.Nav2LaserModel`: weights multiplied by
``1 + sum pz^3``, or by the product for ``likelihood_field_prob``), its odometry model (``diff``:
[PR] Table 5.6 with nav2's two deviations, the library's own), updates only where the odometry
has moved ``update_min_d`` or turned ``update_min_a`` since the last, resampling at every update
with KLD sampling (pf_err 0.05, pf_z 0.99, 500 to ``max_particles``), recovery as nav2 makes
it where the file sets ``recovery_alpha_slow`` / ``_fast`` (nav2's default 0: none;
:class:`~sensormodels.localization.AugmentedMCL` with ``nav2``), no tempering, the estimate
the heaviest cluster's mean; a global start spreads ``max_particles`` uniformly over the free
cells (nav2's global localization), a tracking start draws them around its pose with nav2's
initial covariance (0.5 m, 0.5 m, pi / 12). Departures: resampling is low-variance ([PR]
Table 4.4) where nav2 draws independently; nav2's beam skipping (off by default) is not
reproduced.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import presets
from ..grid import OccupancyGrid
from ..learning import motion_steps
from ..localization import AugmentedMCL, KLDSampling, MonteCarloLocalization
from ..models.motion_odometry import OdometryMotionModel
from ..scan import ScanLog
from .laser_model import Nav2LaserModel
from .scoring import Nav2Laser


def nav2_filter(
    doc: dict[str, Any], grid: OccupancyGrid, log: ScanLog, rng: int
) -> MonteCarloLocalization:
    """The filter a nav2 parameter document (nav2's names; nav2's defaults where it is silent)
    sets up on ``grid`` for ``log``'s laser."""
    full = presets.NAV2 | {"max_particles": 2000, "min_particles": 500} | doc
    laser = Nav2Laser.from_document(full)
    file_range = float(full.get("laser_max_range", -1.0))
    model = Nav2LaserModel(laser, grid, file_range if file_range > 0 else log.range_max)
    motion = OdometryMotionModel(*(float(full[f"alpha{k}"]) for k in range(1, 5)))
    slow, fast = float(full["recovery_alpha_slow"]), float(full["recovery_alpha_fast"])
    return MonteCarloLocalization(
        grid,
        model,
        motion,
        int(full["max_particles"]),
        sensor_pose=log.sensor_pose,
        max_beams=int(full["max_beams"]),
        resample_threshold=1.0,
        rng=rng,
        kld=KLDSampling(min_particles=int(full["min_particles"])),
        recovery=AugmentedMCL(slow, fast, nav2=True) if slow > 0 or fast > 0 else None,
    )


def follow(
    log: ScanLog,
    grid: OccupancyGrid,
    doc: dict[str, Any],
    start: np.ndarray | None,
    rng: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """nav2 mode along ``log`` with the parameters ``doc``, from ``start`` (nav2's initial
    covariance around it) or, where None, a global start: the scans where the filter updated
    (the first and nav2's steps), the (K, 3) estimates there and the particle counts."""
    full = presets.NAV2 | doc
    _, end, motion = motion_steps(log, full["update_min_d"], full["update_min_a"])
    mcl = nav2_filter(doc, grid, log, rng)
    if start is None:
        mcl.initialize_global()
    else:
        mcl.initialize(start, np.diag(presets.NAV2_INITIAL_SD) ** 2)
    mcl.update(log.scan(0))
    estimates, counts = [mcl.estimate()[0]], [len(mcl.particles)]
    for e, m in zip(end, motion, strict=True):
        mcl.predict(m)
        mcl.update(log.scan(int(e)))
        estimates.append(mcl.estimate()[0])
        counts.append(len(mcl.particles))
    return np.concatenate([[0], end]), np.array(estimates), np.array(counts)
