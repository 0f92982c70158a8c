"""Occupancy grid mapping with known poses ([PR] Tables 9.1 and 9.2), in the Rust core.

Each beam is traversed exactly (Amanatides-Woo): the cells it crosses before its end point
receive ``log(p_free / (1 - p_free))``, the cell of the end point ``log(p_occupied / (1 -
p_occupied))``. No-return readings (and returns beyond ``clear_range``) clear free space up to
``clear_range`` and mark nothing occupied; invalid readings are skipped and counted.

Deviation from [PR]: Table 9.2's obstacle thickness alpha is one cell (the end point's cell) and
its beam width beta the beam itself. Log-odds are not clamped: Table 9.1 adds them without bound.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.special import expit

from . import _core
from ._validation import as_float_array, as_pose, as_poses, as_vector, of_type, positive
from .errors import InvalidArgumentError, ShapeError
from .geometry import end_points
from .grid import FREE_THRESH, OCCUPIED_THRESH, OccupancyGrid
from .memory import memory_limit as budget
from .scan import BeamClass, ScanLog, classify

DEFAULT_CLEAR_RANGE = 20.0


@dataclass(frozen=True)
class MapResult:
    """The map and what went into it."""

    grid: OccupancyGrid
    log_odds: np.ndarray
    """(height, width) float32 log-odds of occupancy, row 0 at the bottom."""
    hits: int
    """Beams that marked their end point occupied."""
    cleared: int
    """No-returns, that only cleared free space."""
    skipped: int
    """Invalid readings (NaN, -inf, below range_min) not used."""
    off_grid_updates: int
    """Cell updates that fell outside the grid (0 when the grid is sized from the scans)."""


def _log_odds(p: float, name: str) -> float:
    if not 0 < p < 1:
        raise InvalidArgumentError(f"{name}: {p}; expected a probability strictly between 0 and 1")
    return float(np.log(p / (1 - p)))


def map_extent(
    ranges: np.ndarray,
    angles: np.ndarray,
    poses: np.ndarray,
    sensor_pose: np.ndarray,
    range_min: float,
    range_max: float,
    clear_range: float,
    resolution: float,
) -> tuple[int, int, tuple[float, float, float]]:
    """(width, height, origin) of the smallest grid, aligned to ``resolution``, that holds every
    sensor position and every cell a beam updates, with one cell of margin."""
    kind = classify(ranges, range_min, range_max)
    with np.errstate(invalid="ignore"):
        reach = np.where(kind == BeamClass.VALID, ranges, np.nan)
    reach[kind == BeamClass.NO_RETURN] = clear_range
    points = end_points(reach, angles, poses, sensor_pose).reshape(-1, 2)
    sensors = end_points(np.zeros(1), np.zeros(1), poses, sensor_pose).reshape(-1, 2)
    points = np.concatenate([points[np.isfinite(points).all(axis=1)], sensors])
    low = np.floor(points.min(axis=0) / resolution) - 1
    high = np.floor(points.max(axis=0) / resolution) + 2
    width, height = (high - low).astype(int)
    return int(width), int(height), (float(low[0] * resolution), float(low[1] * resolution), 0.0)


def _inverse_model(p_occupied: float, p_free: float) -> tuple[float, float]:
    """The log-odds of a hit cell and of a crossed cell ([PR] Table 9.2's l_occ, l_free)."""
    l_occ, l_free = _log_odds(p_occupied, "p_occupied"), _log_odds(p_free, "p_free")
    if not (l_occ > 0 > l_free):
        raise InvalidArgumentError(
            f"p_occupied, p_free: ({p_occupied}, {p_free}); expected p_free < 0.5 < p_occupied"
        )
    return l_occ, l_free


def _scan_inputs(
    scans: ScanLog, clear_range: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The scans' ranges, bearings and mount, and how far no-returns clear (default
    ``min(range_max, 20 m)``), checked."""
    reach = min(scans.range_max, DEFAULT_CLEAR_RANGE) if clear_range is None else clear_range
    return (
        as_float_array("ranges", scans.ranges),
        as_vector("angles", scans.angles),
        as_pose("sensor_pose", scans.sensor_pose),
        positive("clear_range", reach),
    )


def _robot_poses(scans: ScanLog, poses: npt.ArrayLike | None) -> np.ndarray:
    """The robot poses to map from: ``poses``, or the log's own, one per scan."""
    of_type("scans", scans, ScanLog, "a ScanLog")
    given = scans.poses if poses is None else poses
    if given is None:
        raise InvalidArgumentError(f"poses: {scans.source} has no poses; pass poses=")
    robot_poses = as_poses("poses", given)
    if robot_poses.shape[0] != len(scans):
        raise ShapeError(f"poses: {robot_poses.shape[0]} poses for {len(scans)} scans")
    return robot_poses


def _batches(m: int, progress: Callable[[int, int], None] | None) -> list[slice]:
    """The scans in one batch, or in about 50 (at least 16 scans each) to report progress."""
    batch = m if progress is None else max(16, m // 50)
    return [slice(first, min(first + batch, m)) for first in range(0, m, max(batch, 1))]


def posterior(log_odds: np.ndarray) -> np.ndarray:
    """The occupancy p = 1 - 1 / (1 + exp(l)) of each cell ([PR] Table 9.1's log odds
    inverted), by scipy's logistic function: no overflow where thousands of hits pile up."""
    out: np.ndarray = expit(log_odds.astype(np.float64))
    return out


def _log_odds_grid(width: int, height: int, resolution: float, memory_limit: int) -> np.ndarray:
    """The map's zeroed log-odds, refused where its cells would take over ``memory_limit``
    bytes to build (16 a cell: log-odds, posterior, states)."""
    need = 16 * width * height
    if need > memory_limit:
        raise InvalidArgumentError(
            f"resolution: {resolution} m makes a {width} x {height}-cell map ({need / 1e9:.3g} "
            f"GB to build), above the memory_limit of {memory_limit / 1e9:.3g} GB"
        )
    return np.zeros((height, width), dtype=np.float32)


def build_map(
    scans: ScanLog,
    resolution: float = 0.05,
    *,
    poses: npt.ArrayLike | None = None,
    clear_range: float | None = None,
    p_occupied: float = 0.7,
    p_free: float = 0.4,
    occupied_thresh: float = OCCUPIED_THRESH,
    free_thresh: float = FREE_THRESH,
    progress: Callable[[int, int], None] | None = None,
    memory_limit: int | None = None,
) -> MapResult:
    """Build an occupancy grid from scans taken at known poses.

    Parameters
    ----------
    scans : ScanLog
        The scans; their ``sensor_pose`` is the laser's mounting pose.
    resolution : float
        Cell side, metres.
    poses : (M, 3) array, optional
        Robot poses of the scans; default ``scans.poses`` (a corrected log's reference poses).
    clear_range : float, optional
        How far no-return readings clear free space; default ``min(scans.range_max, 20 m)``.
    p_occupied, p_free : float
        Inverse sensor model: probability of occupancy of a hit cell and of a crossed cell.
    occupied_thresh, free_thresh : float
        map_server thresholds turning the posterior into cell states.
    progress : callable(done, total), optional
        Called after each batch of scans.
    memory_limit : int
        Bytes the map may take to build (16 a cell; default :mod:`sensormodels.memory`'s).

    Returns
    -------
    MapResult, with the grid (its ``probability`` is the posterior, cells never observed 0.5).

    References
    ----------
    [PR] Table 9.1 (occupancy_grid_mapping), Table 9.2 (inverse_range_sensor_model)."""
    resolution = positive("resolution", resolution)
    l_occ, l_free = _inverse_model(p_occupied, p_free)
    robot_poses = _robot_poses(scans, poses)
    ranges, angles, mount, reach = _scan_inputs(scans, clear_range)
    width, height, origin = map_extent(
        ranges, angles, robot_poses, mount, scans.range_min, scans.range_max, reach, resolution
    )
    log_odds = _log_odds_grid(width, height, resolution, budget(memory_limit))
    totals = np.zeros(4, dtype=np.int64)
    model = [l_occ, l_free, scans.range_min, scans.range_max, reach]
    for part in _batches(len(scans), progress):
        parts = (ranges[part], angles, robot_poses[part], list(mount))
        totals += _core.accumulate_scans(log_odds, resolution, list(origin[:2]), *parts, model)
        if progress is not None:
            progress(part.stop, len(scans))
    thresholds = {"occupied_thresh": occupied_thresh, "free_thresh": free_thresh}
    grid = OccupancyGrid.from_probability(posterior(log_odds), resolution, origin, **thresholds)
    hits, cleared, skipped, off_grid = (int(v) for v in totals)
    return MapResult(grid, log_odds, hits, cleared, skipped, off_grid)
