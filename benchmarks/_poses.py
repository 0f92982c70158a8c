"""The poses and rays the benchmarks cast from: uniform over the whole map (range_libc's
query set) or uniform in its free cells (AMCL's), headings uniform."""

from __future__ import annotations

import numpy as np

import sensormodels as sm


def uniform_poses(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` poses (x, y, theta) uniform over the map's rectangle."""
    x0, y0, _ = grid.origin
    return np.column_stack(
        [
            x0 + rng.uniform(0, grid.width * grid.resolution, n),
            y0 + rng.uniform(0, grid.height * grid.resolution, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )


def free_poses(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` poses uniform in the free cells (a cell, then a point in it)."""
    free = np.argwhere(grid.state == sm.CellState.FREE)
    pick = free[rng.integers(0, len(free), n)]
    x0, y0, _ = grid.origin
    return np.column_stack(
        [
            x0 + (pick[:, 1] + rng.uniform(0, 1, n)) * grid.resolution,
            y0 + (pick[:, 0] + rng.uniform(0, 1, n)) * grid.resolution,
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
