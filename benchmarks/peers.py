"""The peers a benchmark compares with in the same run, on the same queries: range_libc (the
``bench`` extra: ``pip install "cython<3" setuptools wheel numpy`` then
``pip install --no-build-isolation ".[bench]"``) and the plain C exact traversal
(``benchmarks/c/exact_traversal.c``, compiled here with the system's gcc). A peer that cannot be
loaded is None, with the reason in :data:`SKIPPED`.

Both peers work in grid units (a cell is 1): world rays are converted before the clock starts,
their answers converted back after it stops. Neither has an unknown-cell policy: each is given
the blocked mask of the policy measured (occupied cells, or occupied and unknown). range_libc's
fused calls (``calc_range_repeat_angles_eval_sensor_model``) are compiled out of the package's
build (``ROS_WORLD_TO_GRID_CONVERSION 0`` makes them empty), so its particle-scenario figure is
``calc_range_many`` on every (pose, beam) ray: a lower bound of what the fused call would cost.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm

SKIPPED: dict[str, str] = {}
C_SOURCE = Path(__file__).parent / "c" / "exact_traversal.c"

#: range_libc's caster for each of ours ("exact" is the C traversal's).
RANGE_LIBC = {
    "bresenham": "PyBresenhamsLine",
    "marching": "PyRayMarching",
    "cddt": "PyCDDTCast",
    "pcddt": "PyCDDTCast",
    "lut": "PyGiantLUTCast",
}


def blocked_mask(grid: sm.OccupancyGrid, unknown: str) -> np.ndarray:
    """The cells that stop a ray under the policy ``unknown``, as uint8 rows (y) x columns."""
    blocked = grid.state == sm.CellState.OCCUPIED
    if unknown == "occupied":
        blocked |= grid.state == sm.CellState.UNKNOWN
    return np.ascontiguousarray(blocked, dtype=np.uint8)


def to_cells(grid: sm.OccupancyGrid, rays: np.ndarray) -> np.ndarray:
    """World rays (x, y, theta) in grid units: column, row, heading."""
    x0, y0, _ = grid.origin
    return np.column_stack(
        [(rays[:, 0] - x0) / grid.resolution, (rays[:, 1] - y0) / grid.resolution, rays[:, 2]]
    )


def _range_libc() -> Any:
    try:
        import range_libc
    except ImportError as exc:
        SKIPPED["range_libc"] = f"not installed ({exc}): pip install the bench extra"
        return None
    return range_libc


def range_libc_caster(
    grid: sm.OccupancyGrid, method: str, unknown: str, max_cells: int, theta_bins: int
) -> Callable[[np.ndarray], np.ndarray] | None:
    """range_libc's counterpart of ``method``: a function of float32 cell rays (N, 3) giving
    ranges in cells, or None where range_libc is absent or has none."""
    rl = _range_libc()
    if rl is None or method not in RANGE_LIBC:
        return None
    omap = rl.PyOMap(blocked_mask(grid, unknown))
    cls = getattr(rl, RANGE_LIBC[method])
    caster = cls(omap, max_cells, theta_bins) if method in ("cddt", "pcddt", "lut") else None
    caster = caster or cls(omap, max_cells)
    if method == "pcddt":
        caster.prune()

    def cast(cells: np.ndarray) -> np.ndarray:
        out = np.empty(len(cells), np.float32)
        caster.calc_range_many(cells, out)
        return out

    cast.omap = omap  # type: ignore[attr-defined]  # keeps the map alive with the caster
    return cast


def c_exact(
    grid: sm.OccupancyGrid, unknown: str, max_cells: float
) -> Callable[[np.ndarray], np.ndarray] | None:
    """The C exact traversal on ``grid`` under ``unknown``: a function of float64 cell rays
    (N, 3) giving ranges in cells, or None without gcc."""
    lib = _compiled()
    if lib is None:
        return None
    mask = blocked_mask(grid, unknown)
    h, w = mask.shape

    def cast(cells: np.ndarray) -> np.ndarray:
        rays = np.ascontiguousarray(cells, dtype=np.float64)
        out = np.empty(len(rays))
        lib.cast_many(
            mask.ctypes.data, w, h, ctypes.c_double(max_cells), rays.ctypes.data,
            out.ctypes.data, len(rays),
        )  # fmt: skip
        return out

    return cast


_LIB: list[Any] = []


def _compiled() -> Any:
    if _LIB:
        return _LIB[0]
    gcc = shutil.which("gcc")
    if gcc is None:
        SKIPPED["C exact traversal"] = "no gcc on PATH"
        return None
    out = Path(tempfile.mkdtemp()) / "exact_traversal.so"
    flags = ["-O3", "-march=native", "-shared", "-fPIC"]
    subprocess.run([gcc, *flags, str(C_SOURCE), "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.cast_many.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_double]
    lib.cast_many.argtypes += [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    _LIB.append(lib)
    return lib


def ratio_spread(peer: list[float], ours: list[float]) -> dict[str, float]:
    """The ratio peer / ours of each interleaved round, summarised: its median and quartiles.
    A ratio within a round cancels the machine's slow spells that both casters of the round
    share (another tenant's load moved whole-run medians by 25-40 %)."""
    ratios = np.array(peer) / np.array(ours)
    q25, q50, q75 = np.quantile(ratios, [0.25, 0.5, 0.75])
    return {"ratio": float(q50), "ratio_q25": float(q25), "ratio_q75": float(q75)}
