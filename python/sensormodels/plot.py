"""Pictures with matplotlib: maps, trajectories and scans drawn on them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .geometry import end_points
from .grid import CellState, OccupancyGrid
from .io.log import ScanLog

#: Grey levels of free, occupied and unknown cells, as map_server's images show them.
STATE_SHADES = {CellState.FREE: 254, CellState.OCCUPIED: 0, CellState.UNKNOWN: 205}


def map_image(grid: OccupancyGrid) -> np.ndarray:
    """(height, width) uint8 grey image of the cell states, row 0 at the bottom."""
    lut = np.zeros(3, dtype=np.uint8)
    for state, shade in STATE_SHADES.items():
        lut[state] = shade
    return lut[grid.state]


def plot_map(
    grid: OccupancyGrid,
    ax: Any = None,
    log: ScanLog | None = None,
    scans: list[int] | None = None,
    poses: np.ndarray | None = None,
) -> Any:
    """Draw ``grid`` in world coordinates; optionally a trajectory and the end points of scans.

    ``scans`` are indices into ``log``, drawn at ``poses`` (default ``log.poses``).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 8))
    ax.imshow(
        map_image(grid),
        origin="lower",
        cmap="gray",
        vmin=0,
        vmax=255,
        extent=grid.extent,
        interpolation="nearest",
    )
    if log is not None:
        at = log.poses if poses is None else poses
        if at is not None:
            ax.plot(at[:, 0], at[:, 1], "-", color="tab:blue", lw=0.8, label="trajectory")
            for k, i in enumerate(scans or []):
                pts = end_points(log.ranges[i], log.angles, at[i], log.sensor_pose)[0]
                ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color=f"C{(k % 8) + 1}")
                ax.plot(*at[i, :2], "o", ms=4, color=f"C{(k % 8) + 1}")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    return ax


def save_map_picture(grid: OccupancyGrid, path: str | Path, **kwargs: Any) -> Path:
    """Write :func:`plot_map`'s picture to a PNG file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    plot_map(grid, ax=ax, **kwargs)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
