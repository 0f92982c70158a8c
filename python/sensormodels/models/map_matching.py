"""Map matching, [PR] 6.5 and equation 6.34 (the lecture's "generate small, local maps from
sensor data and match local maps against global model"), the correlation in the Rust core.

A :class:`LocalMap` is an occupancy grid in the robot's frame, built from the last few scans
(:meth:`LocalMap.from_scans`, the project's log-odds mapping, [PR] Table 9.1); cells no beam
observed are unknown. At a pose x it is laid on the global map and

    rho = sum (m - mean)(l - mean) / sqrt(sum (m - mean)^2 sum (l - mean)^2),
    mean = (sum m + sum l) / (2 N),   p(m_local | x, m) = max(rho, 0),

over the N cells both maps know (eq. 6.34, one mean for both maps). Two departures, both
parameters of :class:`MapMatchingParams`: ``floor`` (0 in eq. 6.34; 0.01 by default) is the
least p, for the reason the beam model has z_rand: a particle filter must not lose every
particle to one local map that matches nowhere (a dynamic obstacle, a glass wall); and a pose
where fewer than ``min_overlap`` of the local map's known cells fall on known global cells
scores the floor (a correlation over a few cells at the map's edge is noise, not evidence).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_float_array, as_pose, as_poses, of_type, positive, real
from ..errors import InvalidArgumentError, ShapeError
from ..geometry import compose, relative
from ..grid import CellState, OccupancyGrid
from ..mapping import build_map
from ..scan import ScanLog, spread
from .contract import Array, ContractModel


@dataclass(frozen=True)
class LocalMap:
    """Occupancy probabilities ``(H, W)`` in the robot's frame (NaN: unknown), the cell side and
    the robot-frame position of cell (0, 0)'s lower-left corner (rows from the bottom)."""

    probability: Array
    resolution: float
    origin: tuple[float, float]

    def __post_init__(self) -> None:
        p = as_float_array("probability", self.probability)
        if p.ndim != 2 or p.size == 0:
            raise ShapeError(f"probability: shape {p.shape}; expected a (H, W) grid")
        object.__setattr__(self, "probability", p)
        object.__setattr__(self, "resolution", positive("resolution", self.resolution))

    @classmethod
    def from_scans(
        cls, scans: ScanLog, poses: npt.ArrayLike, resolution: float = 0.05, **mapping: Any
    ) -> LocalMap:
        """The map of ``scans`` taken at robot ``poses`` (odometry will do: only their motion
        relative to the last matters), in the frame of the last pose; ``mapping`` goes to
        :func:`sensormodels.build_map`."""
        of_type("scans", scans, ScanLog, "a ScanLog")
        p = as_poses("poses", poses, finite=True)
        if p.shape != (len(scans), 3):
            raise ShapeError(f"poses: shape {p.shape}; expected ({len(scans)}, 3)")
        relative_poses = relative(np.broadcast_to(p[-1], p.shape), p)
        built = build_map(scans, resolution, poses=relative_poses, **mapping)
        prob = np.where(built.log_odds == 0, np.nan, built.grid.probability)
        x0, y0, _ = built.grid.origin
        return cls(prob, built.grid.resolution, (float(x0), float(y0)))

    @classmethod
    def cut(cls, grid: OccupancyGrid, pose: npt.ArrayLike, size: float) -> LocalMap:
        """The square of side ``size`` m of ``grid`` around ``pose``, in its frame (a local map
        the global map itself would give: the tests' and the global search's exact case)."""
        of_type("grid", grid, OccupancyGrid, "an OccupancyGrid")
        size = positive("size", size)
        if size > grid.resolution * (grid.width + grid.height):
            raise InvalidArgumentError(f"size: {size} m; expected at most the map's extent")
        n = max(2, round(size / grid.resolution))
        half = n * grid.resolution / 2
        centres = (np.arange(n) + 0.5) * grid.resolution - half
        gx, gy = np.meshgrid(centres, centres)
        world = compose(
            as_pose("pose", pose),
            np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n * n)]),
        )
        cells = grid.world_to_cell(world[:, :2])
        on = grid.contains(cells)
        flat = np.full(n * n, np.nan)
        known = grid.probability[cells[on, 1], cells[on, 0]]
        unknown = grid.state[cells[on, 1], cells[on, 0]] == CellState.UNKNOWN
        flat[on] = np.where(unknown, np.nan, known)
        return cls(flat.reshape(n, n), grid.resolution, (-half, -half))

    def cells(self) -> Array:
        """The known cells ``(K, 3)``: centre x, y in the robot frame, probability."""
        rows, cols = np.nonzero(np.isfinite(self.probability))
        x = self.origin[0] + (cols + 0.5) * self.resolution
        y = self.origin[1] + (rows + 0.5) * self.resolution
        return np.ascontiguousarray(np.column_stack([x, y, self.probability[rows, cols]]))


@dataclass(frozen=True)
class MapMatchingParams:
    """``min_overlap``: the share of the local map's known cells that must fall on known global
    cells for the correlation to count; ``floor``: the least p (eq. 6.34: 0)."""

    min_overlap: float = 0.5
    floor: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "min_overlap", real("min_overlap", self.min_overlap))
        object.__setattr__(self, "floor", real("floor", self.floor))
        if not 0.0 < self.min_overlap <= 1.0:
            raise InvalidArgumentError(f"min_overlap: {self.min_overlap}; expected (0, 1]")
        if not 0.0 <= self.floor < 1.0:
            raise InvalidArgumentError(f"floor: {self.floor}; expected [0, 1)")


class MapMatchingModel(ContractModel):
    """Eq. 6.34 bound to a global map (see the module notes): ``log_likelihood(local_map,
    poses)``; ``max_beams`` keeps that many of the local map's known cells, evenly spread;
    ``sensor_pose`` is the local map's frame on the robot (0 for :meth:`LocalMap.from_scans`,
    which already holds the laser's mounting); a local map with no known cell scores 0."""

    def __init__(self, grid: OccupancyGrid, params: MapMatchingParams | None = None) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise InvalidArgumentError(
                f"grid: expected an OccupancyGrid, got {type(grid).__name__}"
            )
        of_type("params", params, MapMatchingParams, "MapMatchingParams or None", optional=True)
        self.grid, self.params = grid, params or MapMatchingParams()
        prob = np.where(grid.state == CellState.UNKNOWN, np.nan, grid.probability)
        self._global = np.ascontiguousarray(prob, dtype=float)

    def _cells(self, local: Any, max_beams: int | None) -> tuple[Array, int]:
        if not isinstance(local, LocalMap):
            raise InvalidArgumentError(
                f"measurement: expected a LocalMap, got {type(local).__name__}"
            )
        cells = local.cells()
        kept, _ = spread(np.arange(len(cells)), max_beams)
        return np.ascontiguousarray(cells[kept]), len(cells) - len(kept)

    def correlation(self, local: LocalMap, poses: npt.ArrayLike) -> tuple[Array, Array]:
        """rho of eq. 6.34 at each pose and the number of cells it was taken over."""
        cells, _ = self._cells(local, None)
        return self._correlate(cells, as_poses("poses", poses, finite=False))

    def _correlate(self, cells: Array, poses: Array) -> tuple[Array, Array]:
        x0, y0, _ = self.grid.origin
        out = _core.map_correlations(self._global, self.grid.resolution, [x0, y0], cells, poses)
        return out[:, 0], out[:, 1]

    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        cells, _ = self._cells(measurement, max_beams)
        finite = np.asarray(np.isfinite(poses).all(axis=1), dtype=bool)
        if len(cells) == 0:  # nothing to score: the log of an empty product
            return np.where(finite, 0.0, np.nan)
        at = compose(np.where(finite[:, None], poses, 0.0), sensor_pose)
        at[~finite] = np.nan
        rho, n = self._correlate(cells, np.ascontiguousarray(at))
        enough = n >= self.params.min_overlap * len(cells)
        p = np.where(
            enough & np.isfinite(rho), np.maximum(rho, self.params.floor), self.params.floor
        )
        with np.errstate(divide="ignore"):
            out: Array = np.where(finite, np.log(p), np.nan)
        return out

    def counts(
        self, measurement: Any, *, max_beams: int | None = None, poses: npt.ArrayLike | None = None
    ) -> dict[str, int]:
        """Known local cells scored, and those left out by ``max_beams``."""
        cells, left = self._cells(measurement, max_beams)
        return {"scored": len(cells), "max_beams": left}

    def global_search(
        self,
        local: LocalMap,
        step: tuple[float, float, float] = (0.1, 0.1, np.radians(5.0)),
        max_cells: int | None = 2000,
    ) -> tuple[Array, float]:
        """The best pose of a coarse grid over the map's free cells (``step`` m, m, rad) and its
        correlation: map matching's global localization, on ``max_cells`` of the local map's
        known cells, evenly spread (None: all; a coarse grid needs no more)."""
        steps = as_float_array("step", step)
        if steps.shape != (3,) or not (np.isfinite(steps).all() and (steps > 0).all()):
            raise InvalidArgumentError(f"step: {step!r}; expected three positive steps (m, m, rad)")
        step = tuple(steps)
        free = np.argwhere(self.grid.state == 0)
        res, (x0, y0, _) = self.grid.resolution, self.grid.origin
        xy = np.column_stack([x0 + (free[:, 1] + 0.5) * res, y0 + (free[:, 0] + 0.5) * res])
        xy = np.unique(np.round(xy / np.asarray(step[:2])) * np.asarray(step[:2]), axis=0)
        thetas = np.arange(-np.pi, np.pi, step[2])
        poses = np.column_stack([np.repeat(xy, len(thetas), axis=0), np.tile(thetas, len(xy))])
        score = self._evaluate(local, poses, np.zeros(3), max_cells)
        best = int(np.nanargmax(np.where(np.isfinite(score), score, -np.inf)))
        return poses[best], float(np.exp(score[best]))
