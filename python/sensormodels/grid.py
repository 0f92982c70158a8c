"""The occupancy grid, after ROS map_server and nav_msgs/OccupancyGrid.

``data`` is an int8 ``(height, width)`` array of nav_msgs values (-1 unknown, 0 free ... 100
occupied) whose row 0 is the bottom row of the map (the row at ``origin``), so ``data[j, i]`` is
the cell at column ``i`` (x) and row ``j`` (y). Images are the other way up: image row 0 is the top
of the map, and :mod:`sensormodels.io.map_server` flips them on reading and writing.

Cell states follow map_server's thresholds and nav2_amcl's reading of its output: 0 is free, 100
is occupied, anything else (-1, or a scale-mode value between the thresholds) is unknown. What
unknown and off-map cells mean is an explicit option of each model, never decided here.
"""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_float_array, as_path, choice, positive
from .errors import FileFormatError, InvalidArgumentError, ShapeError
from .io import map_server

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


class CellState(enum.IntEnum):
    """Cell states, with the codes the Rust core uses."""

    FREE = 0
    OCCUPIED = 1
    UNKNOWN = 2


def states_from_data(data: np.ndarray) -> np.ndarray:
    """:class:`CellState` codes (uint8) of nav_msgs occupancy values."""
    states = np.full(data.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[data == 0] = CellState.FREE
    states[data == 100] = CellState.OCCUPIED
    return states


def data_from_probability(
    probability: np.ndarray, occupied_thresh: float, free_thresh: float
) -> np.ndarray:
    """map_server's trinary rule: 100 where p > occupied_thresh, 0 where p < free_thresh, or -1."""
    data = np.full(probability.shape, -1, dtype=np.int8)
    with np.errstate(invalid="ignore"):
        data[probability > occupied_thresh] = 100
        data[probability < free_thresh] = 0
    return data


class OccupancyGrid:
    """A 2-D occupancy grid map.

    Parameters
    ----------
    data : (height, width) int array
        nav_msgs/OccupancyGrid values: -1 unknown, 0 free, 100 occupied, 1..99 in between
        (unknown to the models). Row 0 is the bottom row, at ``origin``.
    resolution : float
        Cell side, metres.
    origin : (x, y, yaw)
        Pose of the lower-left corner of cell (0, 0) in the world frame; yaw must be 0.
    probability : (height, width) float array, optional
        Occupancy probability of each cell where known (NaN elsewhere); by default ``data / 100``.
    occupied_thresh, free_thresh : float
        The thresholds that produced ``data`` (kept for writing the map back).
    """

    def __init__(
        self,
        data: npt.ArrayLike,
        resolution: float,
        origin: npt.ArrayLike = (0.0, 0.0, 0.0),
        *,
        probability: npt.ArrayLike | None = None,
        occupied_thresh: float = OCCUPIED_THRESH,
        free_thresh: float = FREE_THRESH,
    ) -> None:
        array = np.asarray(data)
        if array.ndim != 2 or 0 in array.shape:
            raise ShapeError(f"data: expected a non-empty (height, width) array, got {array.shape}")
        if not np.issubdtype(array.dtype, np.integer):
            raise InvalidArgumentError(
                f"data: expected integer occupancy values, got {array.dtype}"
            )
        if array.min() < -1 or array.max() > 100:
            raise InvalidArgumentError(
                f"data: values from {array.min()} to {array.max()}; expected -1 (unknown) or 0..100"
            )
        self._data = np.ascontiguousarray(array, dtype=np.int8)
        self._data.setflags(write=False)
        self._resolution = positive("resolution", resolution)
        self._origin = _check_origin(origin)
        if not (0 <= free_thresh < occupied_thresh <= 1):
            raise InvalidArgumentError(
                f"free_thresh, occupied_thresh: ({free_thresh}, {occupied_thresh}); "
                "expected 0 <= free_thresh < occupied_thresh <= 1"
            )
        self.occupied_thresh = float(occupied_thresh)
        self.free_thresh = float(free_thresh)
        self._probability = self._check_probability(probability)
        self._states = states_from_data(self._data)
        self._states.setflags(write=False)
        self._core: _core.Grid | None = None

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def from_array(
        cls, data: npt.ArrayLike, resolution: float, origin: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> OccupancyGrid:
        """A grid from nav_msgs values ``(height, width)``, row 0 at the bottom."""
        return cls(data, resolution, origin)

    @classmethod
    def from_probability(
        cls,
        probability: npt.ArrayLike,
        resolution: float,
        origin: npt.ArrayLike = (0.0, 0.0, 0.0),
        occupied_thresh: float = OCCUPIED_THRESH,
        free_thresh: float = FREE_THRESH,
    ) -> OccupancyGrid:
        """A grid from occupancy probabilities (NaN unknown), thresholded as map_server does."""
        p = as_float_array("probability", probability)
        data = data_from_probability(p, occupied_thresh, free_thresh)
        return cls(
            data,
            resolution,
            origin,
            probability=p,
            occupied_thresh=occupied_thresh,
            free_thresh=free_thresh,
        )

    @classmethod
    def from_yaml(cls, path: str | Path, max_pixels: int | None = None) -> OccupancyGrid:
        """Read a ROS map_server map (yaml + pgm / png), its image at most ``max_pixels``; see
        :mod:`sensormodels.io.map_server`."""
        m = map_server.read_map(path, max_pixels)
        try:
            return cls(
                m.data,
                m.resolution,
                m.origin,
                probability=m.probability,
                occupied_thresh=m.occupied_thresh,
                free_thresh=m.free_thresh,
            )
        except InvalidArgumentError as exc:
            raise FileFormatError(Path(path), str(exc)) from None

    def to_yaml(self, path: str | Path, mode: str = "trinary") -> Path:
        """Write yaml + image (pgm for trinary, png for scale) that map_server reads back."""
        path = as_path("path", path)
        choice("mode", mode, ("trinary", "scale"))
        layers = map_server.MapFile(
            self.data,
            self.resolution,
            self.origin,
            self.probability,
            self.occupied_thresh,
            self.free_thresh,
        )
        return map_server.write_map(layers, path, mode=mode)

    # --- properties -------------------------------------------------------------------------
    @property
    def data(self) -> np.ndarray:
        """nav_msgs occupancy values, int8 ``(height, width)``, row 0 at the bottom (read-only)."""
        return self._data

    @property
    def state(self) -> np.ndarray:
        """:class:`CellState` codes, uint8 ``(height, width)`` (read-only)."""
        return self._states

    @property
    def probability(self) -> np.ndarray:
        """Occupancy probability of each cell, NaN where the source gives none (read-only)."""
        return self._probability

    @property
    def resolution(self) -> float:
        """Cell side, metres."""
        return self._resolution

    @property
    def origin(self) -> tuple[float, float, float]:
        """Pose (x, y, yaw) of the lower-left corner of cell (0, 0)."""
        return self._origin

    @property
    def width(self) -> int:
        """Cells along x."""
        return int(self._data.shape[1])

    @property
    def height(self) -> int:
        """Cells along y."""
        return int(self._data.shape[0])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the map in metres, for matplotlib's ``imshow``."""
        x0, y0, _ = self._origin
        return (x0, x0 + self.width * self._resolution, y0, y0 + self.height * self._resolution)

    def counts(self) -> dict[str, int]:
        """Number of free, occupied and unknown cells."""
        free, occupied, unknown = self.core.counts()
        return {"free": free, "occupied": occupied, "unknown": unknown}

    @property
    def core(self) -> _core.Grid:
        """The Rust core's grid (built once, on first use)."""
        if self._core is None:
            self._core = _core.Grid(self._states, self._resolution, list(self._origin[:2]))
        return self._core

    # --- coordinates ------------------------------------------------------------------------
    def world_to_cell(self, xy: npt.ArrayLike) -> np.ndarray:
        """Cells ``(..., 2)`` as int64 ``[column, row]`` holding world points ``(..., 2)``.

        Cells may lie off the map; :meth:`contains` tells which do not.
        """
        points = _points("xy", xy)
        x0, y0, _ = self._origin
        grid = (points - np.array([x0, y0])) / self._resolution
        return np.floor(grid).astype(np.int64)

    def cell_to_world(self, cells: npt.ArrayLike) -> np.ndarray:
        """World coordinates ``(..., 2)`` of the centres of cells ``[column, row]``."""
        c = _points("cells", cells)
        x0, y0, _ = self._origin
        return (c + 0.5) * self._resolution + np.array([x0, y0])

    def contains(self, cells: npt.ArrayLike) -> np.ndarray:
        """Whether each cell ``[column, row]`` lies on the map."""
        c = _points("cells", cells)
        return (
            (c[..., 0] >= 0)
            & (c[..., 0] < self.width)
            & (c[..., 1] >= 0)
            & (c[..., 1] < self.height)
        )

    def __repr__(self) -> str:
        x0, y0, _ = self._origin
        return (
            f"OccupancyGrid({self.width} x {self.height} cells at {self._resolution} m, "
            f"origin ({x0}, {y0}))"
        )

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return (
            np.array_equal(self._data, other._data)
            and self._resolution == other._resolution
            and self._origin == other._origin
        )

    __hash__ = None  # type: ignore[assignment]

    def _check_probability(self, probability: npt.ArrayLike | None) -> np.ndarray:
        if probability is None:
            p = np.where(self._data >= 0, self._data / 100.0, np.nan)
        else:
            p = as_float_array("probability", probability).copy()
            if p.shape != self._data.shape:
                raise ShapeError(
                    f"probability: shape {p.shape} for data of shape {self._data.shape}"
                )
            if np.nanmin(p, initial=0.0) < 0 or np.nanmax(p, initial=1.0) > 1:
                raise InvalidArgumentError("probability: expected values in [0, 1] or NaN")
        p.setflags(write=False)
        return p


def _check_origin(origin: npt.ArrayLike) -> tuple[float, float, float]:
    o = as_float_array("origin", origin)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise InvalidArgumentError(f"origin: {origin!r}; expected three finite numbers [x, y, yaw]")
    if o[2] != 0.0:
        raise InvalidArgumentError(
            f"origin: yaw {o[2]} rad is not supported; expected 0 (a map whose axes are the "
            "world's, as nav2_amcl and every consumer here assume). Rotate the image instead."
        )
    return (float(o[0]), float(o[1]), 0.0)


def _points(name: str, value: npt.ArrayLike) -> np.ndarray:
    points = as_float_array(name, value)
    if points.shape[-1:] != (2,):
        raise ShapeError(f"{name}: expected shape (..., 2), got {points.shape}")
    return points
