"""Ray casting: the expected range z* of every beam from every pose, in the Rust core.

"Determine expected distances by ray-tracing. Expected distances can be pre-processed" (lecture,
"Summary Beam-based Model"). Methods:

========== ==================================================================================
exact      Amanatides-Woo traversal: the distance to the boundary of the first blocked cell.
           The reference for the others.
bresenham  Cell-centre Bresenham as nav2_amcl's ``map_calc_range`` (with its half-cell shift of
           the start cell), for parity with AMCL.
marching   Ray marching on the exact distance transform with conservative steps and an exact
           finish: equal to ``exact`` (to 1e-9 cells). Scans and batches of rays step many
           rays at a time (AVX-512 where the CPU has it): the fastest exact caster.
cddt       Compressed directional distance transform (Walsh & Karaman 2017), ``theta_bins``
           heading bins over [0, pi).
pcddt      CDDT with the interior of solid runs pruned.
lut        A (cell, heading) table of exact ranges from cell centres, u16 in millimetres,
           ``theta_bins`` headings over [0, 2 pi); ``save`` / ``RayCaster.load``.
========== ==================================================================================

Accuracy against ``exact`` (``benchmarks/raycast.py``, 1e6 rays from random free points, max
range 500 cells; share within one cell, mean error in cells; basement / willow-full / synthetic):
``marching`` 1.0 / 0 everywhere; ``bresenham`` 0.58 / 2.6, 0.57 / 4.3, 0.92 / 0.6; ``cddt`` and
``pcddt`` (180 bins) 0.70 / 2.7, 0.72 / 3.9, 0.93 / 0.8; ``lut`` (120 headings) 0.69 / 3.4,
0.76 / 3.9, 0.89 / 1.7. Every approximate method has rare gross errors (a ray that slips past a
corner to max range), so the maximum error is the max range; the mean is the honest summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_path, as_pose, as_poses, as_vector, choice, count, of_type, positive
from .errors import FileFormatError, InvalidArgumentError
from .grid import OccupancyGrid
from .io.files import atomic
from .memory import memory_limit as budget

METHODS = ("exact", "bresenham", "marching", "cddt", "pcddt", "lut")
DEFAULT_THETA_BINS = {"cddt": 180, "pcddt": 180, "lut": 120}
LUT_FORMAT = "sensormodels-lut-2"  # 2: cell-major table


class RayCaster:
    """Expected ranges on an occupancy grid.

    Parameters
    ----------
    grid : OccupancyGrid
    method : one of ``METHODS`` (see the module docs).
    max_range : float
        Longest range returned, metres.
    unknown : {"occupied", "free"}
        Whether unknown cells stop rays ("occupied", as nav2_amcl) or not.
    off_map : {"max_range", "hit"}
        Whether a ray leaving the map returns ``max_range`` (nothing out there), or ends at the
        map's border as at a wall (and a ray starting off the map has range 0).
    theta_bins : int, optional
        Heading bins of ``cddt`` / ``pcddt`` (over pi, default 180) and ``lut`` (over 2 pi,
        default 120).
    memory_limit : int, optional
        Bytes a ``lut``'s table or a ``cddt`` / ``pcddt`` transform may take, and a cast's
        output; above it the constructor (or the cast) refuses, saying how much it needs.
        Default the budget of :mod:`sensormodels.memory` (2 GiB: the 5 cm basement map's lut
        needs 63 MB at 120 headings, range_libc's tiled huge_map 4.2 GB).

    Notes
    -----
    Poses with NaN or inf give NaN ranges for their rays (documented, not an error), so a
    particle filter can pass every particle without filtering.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        method: str = "exact",
        max_range: float = 30.0,
        unknown: str = "occupied",
        off_map: str = "max_range",
        theta_bins: int | None = None,
        memory_limit: int | None = None,
        _lut: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.grid = _grid(grid)
        self.method = choice("method", method, METHODS)
        self.max_range = positive("max_range", max_range)
        self.unknown = choice("unknown", unknown, ("occupied", "free"))
        self.off_map = choice("off_map", off_map, ("max_range", "hit"))
        default = DEFAULT_THETA_BINS.get(method, 1)
        self.theta_bins = bins = default if theta_bins is None else count("theta_bins", theta_bins)
        self.memory_limit = budget(memory_limit)
        if _lut is not None:
            self._core = _core.RayCaster.from_lut(
                grid.core, self.max_range, unknown, off_map, bins, _lut[0], _lut[1]
            )
        else:
            self._core = _core.RayCaster(
                grid.core, method, self.max_range, unknown, off_map, bins, self.memory_limit
            )

    def cast(
        self,
        poses: npt.ArrayLike,
        angles: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> np.ndarray:
        """Ranges ``(N, K)`` in metres from N poses ``(N, 3)`` along K bearings ``(K,)``.

        Bearings are relative to the sensor's heading; ``sensor_pose`` is its mounting pose on
        the robot, composed first.
        """
        p = as_poses("poses", poses, finite=False)  # NaN poses give NaN ranges
        a = as_vector("angles", angles)
        mount = as_pose("sensor_pose", sensor_pose)
        self._check_output("poses", len(p), a.size)
        return self._core.cast(p, a, list(mount))

    def cast_rays(self, rays: npt.ArrayLike) -> np.ndarray:
        """Ranges ``(M,)`` of M rays ``(x, y, theta)`` in the world frame."""
        r = as_poses("rays", rays, finite=False)
        self._check_output("rays", len(r), 1)
        return self._core.cast_rays(r)

    def _check_output(self, name: str, n: int, k: int) -> None:
        """Refuse a cast whose (n, k) float64 output exceeds :attr:`memory_limit`."""
        if 8 * n * k > self.memory_limit:
            raise InvalidArgumentError(
                f"{name}: {n} x {k} ranges would take {8 * n * k:,} bytes, above the "
                f"memory_limit of {self.memory_limit:,} (cast in batches, or raise it)"
            )

    @property
    def nbytes(self) -> int:
        """Bytes the caster holds: its view of the grid and any pre-processing."""
        return int(self._core.bytes())

    def save(self, path: str | Path) -> Path:
        """Save a ``lut`` caster's table (``.npz``) so the map's table is built once."""
        parts = self._core.lut_parts()
        if parts is None:
            raise InvalidArgumentError(f"method: {self.method!r} has no table to save; use 'lut'")
        bins, index, table = parts
        path = as_path("path", path)
        with atomic(path) as tmp, tmp.open("wb") as f:
            np.savez(
                f,
                format=np.array(LUT_FORMAT),
                theta_bins=np.array(bins),
                max_range=np.array(self.max_range),
                unknown=np.array(self.unknown),
                off_map=np.array(self.off_map),
                grid_shape=np.array(self.grid.data.shape),
                index=index,
                table=table,
            )
        return path

    @classmethod
    def load(cls, path: str | Path, grid: OccupancyGrid) -> RayCaster:
        """A ``lut`` caster from a table saved by :meth:`save` for this ``grid``."""
        path, grid = as_path("path", path), _grid(grid)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: lookup table not found")
        try:
            with np.load(path) as saved:
                meta = {k: saved[k] for k in saved.files}
        except (OSError, ValueError) as exc:
            raise FileFormatError(path, f"not a saved lookup table ({exc})") from None
        if str(meta.get("format")) != LUT_FORMAT:
            raise FileFormatError(path, f"not a {LUT_FORMAT} file")
        if tuple(meta["grid_shape"]) != grid.data.shape:
            raise FileFormatError(
                path, f"saved for a {tuple(meta['grid_shape'])} grid, not {grid.data.shape}"
            )
        try:
            return cls(
                grid,
                "lut",
                float(meta["max_range"]),
                str(meta["unknown"]),
                str(meta["off_map"]),
                int(meta["theta_bins"]),
                _lut=(meta["index"], meta["table"]),
            )
        except InvalidArgumentError as exc:
            raise FileFormatError(path, str(exc)) from None

    def __repr__(self) -> str:
        return (
            f"RayCaster({self.method}, max_range={self.max_range}, unknown={self.unknown!r}, "
            f"off_map={self.off_map!r}, theta_bins={self.theta_bins})"
        )


def _grid(grid: OccupancyGrid) -> OccupancyGrid:
    of_type("grid", grid, OccupancyGrid, "an OccupancyGrid")
    return grid


def lut_memory(
    grid: OccupancyGrid, unknown: str = "occupied", theta_bins: int = 120, max_range: float = 30.0
) -> int:
    """Bytes a ``lut`` caster would need for ``grid``, without building it (its build walks
    grow with ``max_range`` up to the map's size)."""
    policy = choice("unknown", unknown, ("occupied", "free"))
    bins, reach = count("theta_bins", theta_bins), positive("max_range", max_range)
    return int(_core.lut_bytes(_grid(grid).core, reach, policy, bins))


def distance_transform(
    grid: OccupancyGrid, unknown: str = "occupied", max_distance: float | None = None
) -> np.ndarray:
    """Exact Euclidean distance (metres, float32 ``(height, width)``) from each cell's centre to
    the nearest occupied cell's centre (Felzenszwalb & Huttenlocher, linear time, in Rust).

    ``unknown`` says whether unknown cells count as obstacles; cells off the map do not. Where
    the map has no obstacle at all the distance is inf; ``max_distance`` clamps it.
    """
    unknown = choice("unknown", unknown, ("occupied", "free"))
    d = _core.distance_transform(_grid(grid).core, unknown)
    if max_distance is not None:
        cap = min(positive("max_distance", max_distance), float(np.finfo(np.float32).max))
        np.minimum(d, np.float32(cap), out=d)
    return d
