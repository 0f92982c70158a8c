"""Occupancy grid mapping from sonar with known poses: [PR] Table 9.1 with Table 9.2's
cone-shaped inverse sensor model, in the Rust core (``sensormodels::sonar::inverse``).

Each reading z frees the cells of its cone nearer than z and marks the arc of thickness
``alpha`` at z occupied; a no-echo reading frees its whole cone out to max range (as Table 9.2
says, though on specular walls it is often a missed wall: see ``docs/sonar.md``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_pose, as_poses, positive
from ..errors import InvalidArgumentError, ShapeError
from ..geometry import compose
from ..grid import FREE_THRESH, OCCUPIED_THRESH, OccupancyGrid
from ..mapping import MapResult, _inverse_model, posterior
from .ring import SonarLog


def build_sonar_map(
    log: SonarLog,
    resolution: float = 0.05,
    *,
    poses: npt.ArrayLike | None = None,
    alpha: float = 0.1,
    p_occupied: float = 0.7,
    p_free: float = 0.4,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> MapResult:
    """The occupancy grid of ``log``'s readings from ``poses`` (default the log's own).

    References
    ----------
    [PR] Table 9.1 (occupancy_grid_mapping), Table 9.2 (inverse_range_sensor_model, cone).
    """
    resolution = positive("resolution", resolution)
    l_occ, l_free = _inverse_model(p_occupied, p_free)
    given = log.poses if poses is None else poses
    if given is None:
        raise InvalidArgumentError(f"poses: {log.source} has no poses; pass poses=")
    robot = as_poses("poses", given)
    if len(robot) != len(log):
        raise ShapeError(f"poses: {len(robot)} poses for {len(log)} scans")
    mounts = compose(as_pose("sensor_pose", sensor_pose), log.ring.mounts)
    k = len(mounts)
    sensors = compose(np.repeat(robot, k, axis=0), np.tile(mounts, (len(robot), 1)))
    ranges = np.ascontiguousarray(log.ranges, dtype=float).ravel()
    reach = log.ring.max_range + alpha
    low = np.floor((sensors[:, :2].min(axis=0) - reach) / resolution)
    high = np.floor((sensors[:, :2].max(axis=0) + reach) / resolution) + 1
    width, height = (high - low).astype(int)
    origin = (float(low[0] * resolution), float(low[1] * resolution), 0.0)
    log_odds = np.zeros((int(height), int(width)), dtype=np.float32)
    model = [l_occ, l_free, positive("alpha", alpha), log.ring.opening, log.ring.max_range]
    hits, cleared, skipped = _core.accumulate_cones(
        log_odds, resolution, list(origin[:2]), np.ascontiguousarray(sensors), ranges, model
    )
    probability = posterior(log_odds)
    grid = OccupancyGrid.from_probability(
        probability, resolution, origin, occupied_thresh=OCCUPIED_THRESH, free_thresh=FREE_THRESH
    )
    return MapResult(grid, log_odds, int(hits), int(cleared), int(skipped), 0)
