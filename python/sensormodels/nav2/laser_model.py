"""nav2_amcl's laser scoring as a measurement model of the contract, so that the particle filter
runs in nav2's arithmetic (:func:`sensormodels.nav2.filter.nav2_filter`).

What nav2 does before scoring, reproduced here: its laser callback turns readings at or below
range_min into range_max; it uses every ``(K - 1) // (max_beams - 1)``-th beam; the beam model
ray casts by Bresenham through the cells, stopping at occupied and unknown cells and at the map's
edge (``map_calc_range``); the field models look the end point's cell up by nav2's rounding
(``MAP_GXWX``: a half-cell shift) in a distance map of the occupied cells (unknown cells are no
obstacle there), the distance capped at ``laser_likelihood_max_dist`` and that cap off the map.
The scoring itself is :class:`~.scoring.Nav2Laser`'s. ``log_likelihood`` returns the log of the
factor nav2 multiplies a particle's weight by: not a log density (the cube sum has none), but
what a filter multiplying its weights by nav2's factor needs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import end_points
from ..grid import OccupancyGrid
from ..models.contract import Array, ContractModel
from ..raycast import RayCaster, distance_transform
from ..scan import LaserScan
from .scoring import BeamQuantities, Nav2Laser


def nav2_beams(count: int, max_beams: int) -> np.ndarray:
    """The beams nav2 uses of ``count``: every ``(count - 1) // (max_beams - 1)``-th."""
    if max_beams < 2:
        raise InvalidArgumentError(f"max_beams: {max_beams}; nav2 needs at least 2")
    step = max((count - 1) // (max_beams - 1), 1)
    return np.arange(0, count, step)


class Nav2LaserModel(ContractModel):
    """nav2's scoring of ``laser`` (:class:`~.scoring.Nav2Laser`) on ``grid`` for scans whose
    range_max is ``range_max`` (nav2's ``laser_max_range``; -1 there means the scan's)."""

    def __init__(self, laser: Nav2Laser, grid: OccupancyGrid, range_max: float) -> None:
        self.laser, self.grid, self.range_max = laser, grid, float(range_max)
        self.caster = RayCaster(
            grid, "bresenham", self.range_max, unknown="occupied", off_map="hit"
        )
        self.distance = distance_transform(grid, unknown="free").astype(float)

    def __repr__(self) -> str:
        return f"Nav2LaserModel({self.laser!r})"

    def counts(
        self, measurement: Any, *, max_beams: int | None = 60, poses: Any = None
    ) -> dict[str, int]:
        """The beams nav2 scores of ``measurement``: the field models skip max-range and NaN
        readings, the beam model none."""
        scan = _scan(measurement)
        used = nav2_beams(len(scan), int(max_beams or len(scan)))
        z = self.readings(scan)[used]
        skipped = 0 if self.laser.laser_model_type == "beam" else int((~(z < self.range_max)).sum())
        return {
            "not_nav2s_beams": len(scan) - used.size,
            "max_range": skipped,
            "scored": used.size - skipped,
        }

    def readings(self, scan: LaserScan) -> Array:
        """The scan's readings as nav2's laser callback passes them on."""
        return np.where(scan.ranges <= scan.range_min, self.range_max, scan.ranges)

    def quantities(
        self, scan: LaserScan, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> BeamQuantities:
        """What nav2 scores of ``scan`` from each of ``poses`` (N, 3)."""
        used = nav2_beams(len(scan), int(max_beams or len(scan)))
        z, angles = self.readings(scan)[used], scan.angles[used]
        if self.laser.laser_model_type == "beam":
            z_star = self.caster.cast(poses, angles, sensor_pose)
            return BeamQuantities(z[None, :], z_star, np.empty(0), self.range_max)
        return BeamQuantities(
            z[None, :],
            np.empty(0),
            self.end_point_distances(z, angles, poses, sensor_pose),
            self.range_max,
        )

    def end_point_distances(
        self, z: Array, angles: Array, poses: Array, sensor_pose: Array
    ) -> Array:
        """(N, B): the distance at each end point's cell by nav2's rounding, inf off the map,
        NaN for readings the field models skip (NaN, at or beyond range_max)."""
        pts = end_points(np.nan_to_num(z, nan=0.0, posinf=0.0), angles, poses, sensor_pose)
        g = self.grid
        i = np.floor((pts[..., 0] - g.origin[0]) / g.resolution + 0.5).astype(np.int64)
        j = np.floor((pts[..., 1] - g.origin[1]) / g.resolution + 0.5).astype(np.int64)
        inside = (i >= 0) & (i < g.width) & (j >= 0) & (j < g.height)
        d = np.full(i.shape, np.inf)
        d[inside] = self.distance[j[inside], i[inside]]
        d[:, ~(z < self.range_max)] = np.nan
        d[~np.isfinite(poses).all(axis=1)] = np.nan
        return d

    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        values = self.laser.log_factor(
            self.quantities(_scan(measurement), poses, sensor_pose, max_beams)
        )
        values[~np.isfinite(poses).all(axis=1)] = np.nan
        return values


def _scan(measurement: Any) -> LaserScan:
    if not isinstance(measurement, LaserScan):
        raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(measurement).__name__}")
    return measurement
