"""Pictures with matplotlib: maps, trajectories and scans drawn on them, in one style
(:data:`STYLE`, applied by every figure this module makes and by :func:`figure` for the docs'
own pictures): fonts readable when a figure is shown at a page's width, light grids, maps cropped
to what is known with a scale bar."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .geometry import end_points
from .grid import CellState, OccupancyGrid
from .io.files import atomic
from .scan import ScanLog

#: The project's figure style (matplotlib rcParams).
STYLE: dict[str, Any] = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "image.interpolation": "antialiased",
}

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
        interpolation="antialiased",
    )
    crop_to_known(ax, grid)
    scale_bar(ax)
    ax.grid(False)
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


def figure(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """A new figure and its axes (``plt.subplots``) on the file-only Agg backend, in
    :data:`STYLE`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.style.use(STYLE)
    return plt.subplots(*args, **kwargs)


_figure = figure


def crop_to_known(
    ax: Any, grid: OccupancyGrid, margin: float = 1.0, occupied_only: bool = False
) -> None:
    """The axes' limits: the known cells' bounding box and ``margin`` metres (the whole map
    where nothing is known); with ``occupied_only`` the occupied cells' (the building, without
    the free cells that long rays through windows and doors add around it)."""
    cells = grid.state == CellState.OCCUPIED if occupied_only else grid.state != CellState.UNKNOWN
    rows, cols = np.nonzero(cells)
    if rows.size == 0:
        return
    x0, y0, _ = grid.origin
    r = grid.resolution
    ax.set_xlim(x0 + cols.min() * r - margin, x0 + (cols.max() + 1) * r + margin)
    ax.set_ylim(y0 + rows.min() * r - margin, y0 + (rows.max() + 1) * r + margin)


def scale_bar(ax: Any) -> None:
    """A bar of a round length (about a fifth of the width) in the lower left corner."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    width = abs(ax.get_xlim()[1] - ax.get_xlim()[0])
    length = float(min((v for v in (1, 2, 5, 10, 20, 50, 100) if v >= width / 8), default=100))
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        f"{length:g} m",
        "lower left",
        pad=0.5,
        frameon=True,
        size_vertical=width / 200,
    )
    ax.add_artist(bar)


def colour_bar(image: Any, ax: Any, label: str) -> Any:
    """A colour bar for ``image`` beside ``ax``, as tall as the axes."""
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    side = make_axes_locatable(ax).append_axes("right", size="4%", pad=0.1)
    return ax.figure.colorbar(image, cax=side, label=label)


def _map_legend_handles() -> list[Any]:
    from matplotlib.patches import Patch

    shade = {CellState.FREE: "free", CellState.OCCUPIED: "occupied", CellState.UNKNOWN: "unknown"}
    return [
        Patch(facecolor=str(STATE_SHADES[state] / 255), edgecolor="0.4", label=label)
        for state, label in shade.items()
    ]


def save(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Lay ``fig`` out, write it to ``path`` (PNG at ``dpi``) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return Path(path)


def save_map_picture(
    grid: OccupancyGrid, path: str | Path, title: str = "occupancy grid", **kwargs: Any
) -> Path:
    """Write :func:`plot_map`'s picture to a PNG file, with a title and a legend."""
    fig, ax = _figure(figsize=(8, 8))
    plot_map(grid, ax=ax, **kwargs)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=_map_legend_handles() + handles, loc="upper right")
    ax.set_title(title)
    return save(fig, path, dpi=110)


def plot_beam_histogram(
    model: Any,
    z: np.ndarray,
    z_exp: np.ndarray,
    z_star: float,
    width: float = 0.05,
    ax: Any = None,
    top: float | None = None,
) -> Any:
    """The lecture's "Approximation Results" picture: a histogram of the readings whose expected
    range is within ``width`` of ``z_star``, with ``model``'s mixture at z* = ``z_star`` and its
    four weighted causes overlaid (max readings drawn as the z_small uniform below max_range,
    or as a bar of the point mass's share)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    near = np.abs(z_exp - z_star) <= width
    readings = np.minimum(z[near], model.max_range)
    top = min(model.max_range, 2.5 * z_star + 1.0) if top is None else top
    shown = readings[readings <= top]
    # Bins of half a sigma, so the hit peak is resolved.
    bins = int(max(120, min(2000, top / (model.sigma_hit / 2))))
    ax.hist(
        shown,
        bins=bins,
        range=(0, top),
        weights=np.full(shown.size, bins / top / max(readings.size, 1)),
        color="0.75",
        label=f"{readings.size} readings, |z* - {z_star:g}| <= {width:g} m",
    )
    grid = np.linspace(0, top, 2000)
    parts = model.components(grid, z_star)
    weights = (model.z_hit, model.z_short, model.z_rand)
    for cause, w in zip(("hit", "short", "rand"), weights, strict=True):
        ax.plot(grid, w * parts[cause], lw=1, label=f"{cause} ({w:.3f})")
    ax.plot(grid, model.pdf(grid, z_star), "k", lw=1.2, label="mixture")
    far = (readings >= model.max_range).mean() if readings.size else 0.0
    # The max readings' point mass, as a bar of its share at the right edge (off the range axis).
    ax.bar(
        top,
        max(far, 1e-12) * bins / top,
        width=top / 40,
        color="tab:purple",
        alpha=0.6,
        label=f"max readings, measured {far:.1%} (z_max {model.z_max:.3f})",
    )
    ax.set_title(f"z* = {z_star:g} m")
    ax.set_xlabel("measured range z [m]")
    ax.set_ylabel("p(z | z*) (log scale)")
    ax.set_yscale("log")
    peak = float(np.max(model.pdf(z_star, z_star)))
    ax.set_ylim(1e-4, 2 * peak)
    ax.set_xlim(0, top * 1.05)
    ax.legend(loc="upper right")
    return ax


def plot_angle_fits(fits: list[Any], label: str, ax: Any = None) -> Any:
    """Per-angle parameters (:func:`sensormodels.learning.fit_by_angle`): the weights and
    sigma_hit against the bin centre in degrees."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    centre = np.degrees([(f.low + f.high) / 2 for f in fits])
    for name in ("z_hit", "z_short", "z_max", "z_rand"):
        ax.plot(centre, [getattr(f.fit.params, name) for f in fits], "o-", ms=3, label=name)
    ax.set_xlabel(f"{label} [deg]")
    ax.set_ylabel("weight")
    ax.set_ylim(0, 1)
    right = ax.twinx()
    right.plot(centre, [f.fit.params.sigma_hit * 100 for f in fits], "k^--", ms=3)
    right.set_ylabel("sigma_hit [cm] (triangles)")
    ax.legend(fontsize=7, loc="center left")
    return ax


def save_fit_pictures(
    model: Any,
    z: np.ndarray,
    z_exp: np.ndarray,
    fit: Any,
    path: str | Path,
    where: tuple[float, float] = (3.0, 4.0),
) -> Path:
    """One PNG with the histograms at z* = 3 m and 4 m (the lecture's 300 cm and 400 cm) and the
    EM trace."""
    fig, axes = _figure(1, 3, figsize=(13, 4.5), gridspec_kw={"width_ratios": [1, 1, 0.7]})
    top = min(model.max_range, 2.5 * max(where) + 1.0)  # one range axis for both histograms
    for ax, z_star in zip(axes[:2], where, strict=True):
        plot_beam_histogram(model, z, z_exp, z_star, ax=ax, top=top)
    axes[1].sharey(axes[0])
    fit.plot(ax=axes[2])
    axes[2].set_title(f"EM: {fit.iterations} iterations")
    return save(fig, path, dpi=100)


def save_field_picture(
    model: Any,
    path: str | Path,
    matches: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
) -> Path:
    """The likelihood field of ``model``'s map as an image (the lecture's San Jose Tech Museum
    figure: bright where an end point is likely), and beside it the map with matched scans:
    each of ``matches`` is (scan end points at the start pose, at the matched pose, the
    matched pose), drawn red and green."""
    grid = model.grid
    fig, axes = _figure(1, 2 if matches else 1, figsize=(14 if matches else 7, 6.5))
    axes = np.atleast_1d(axes)
    shown = axes[0].imshow(
        np.exp(model.field),
        origin="lower",
        cmap="gray",
        extent=grid.extent,
        interpolation="antialiased",
    )
    colour_bar(shown, axes[0], "field: density of an end point [1/m]")
    axes[0].set_title(f"likelihood field, sigma_hit {model.params.sigma_hit:g} m")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].grid(False)
    crop_to_known(axes[0], grid, occupied_only=True)
    if matches:
        plot_map(grid, ax=axes[1])
        crop_to_known(axes[1], grid, occupied_only=True)
        for before, after, pose in matches:
            axes[1].plot(before[:, 0], before[:, 1], "r.", ms=1.5)
            axes[1].plot(after[:, 0], after[:, 1], "g.", ms=1.5)
            axes[1].plot(*pose[:2], "go", ms=3)
        axes[1].set_title("scan-to-map: start (red), matched (green)")
    return save(fig, path, dpi=100)


def save_localization_picture(
    grid: OccupancyGrid,
    path: str | Path,
    reference: np.ndarray,
    estimates: np.ndarray,
    relocalized_at: list[int] | None = None,
) -> Path:
    """The filter's estimates over the map beside the reference trajectory; the scans where the
    filter relocalized (``relocalized_at``) marked, and the other jumps (global search
    settling): steps of the estimate more than 1 m away from the reference's step."""
    fig, ax = _figure(figsize=(8, 8))
    plot_map(grid, ax=ax)
    ax.plot(estimates[:, 0], estimates[:, 1], "-", color="tab:red", lw=1.0, label="MCL estimate")
    ax.plot(reference[:, 0], reference[:, 1], "--", color="tab:green", lw=1.4, label="reference")
    ax.plot(*estimates[0, :2], "x", color="tab:red", ms=8, label="first estimate")
    step = np.hypot(*(np.diff(estimates[:, :2], axis=0) - np.diff(reference[:, :2], axis=0)).T)
    relocalized = np.asarray(relocalized_at or [], dtype=int)
    jumps = np.setdiff1d(np.flatnonzero(step > 1.0) + 1, relocalized)
    for at, marker, colour, label in (
        (jumps, "o", "tab:orange", "jumps > 1 m"),
        (relocalized, "s", "tab:purple", "relocalized"),
    ):
        if at.size:
            ax.plot(
                estimates[at, 0],
                estimates[at, 1],
                marker,
                mfc="none",
                mew=1.5,
                color=colour,
                ms=9,
                label=f"{label} ({at.size})",
            )
    ax.legend(loc="upper right")
    ax.set_title("global localization: estimate and reference")
    return save(fig, path, dpi=110)


def save_particle_gif(
    grid: OccupancyGrid,
    path: str | Path,
    frames: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]],
    fps: int = 5,
) -> Path:
    """An animation (GIF, matplotlib's Pillow writer) of the particle cloud over the map:
    each frame ``(scan, particles (N, 3), estimate (3,), reference (3,))``."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = _figure(figsize=(6, 6))
    plot_map(grid, ax=ax)
    cloud = ax.plot([], [], ".", ms=1, color="tab:orange", alpha=0.5)[0]
    est = ax.plot([], [], "o", ms=5, color="tab:red", label="estimate")[0]
    ref = ax.plot([], [], "+", ms=9, mew=2, color="tab:green", label="reference")[0]
    ax.legend(loc="upper right")

    def draw(k: int) -> list[Any]:
        scan, particles, estimate, reference = frames[k]
        cloud.set_data(particles[:, 0], particles[:, 1])
        est.set_data([estimate[0]], [estimate[1]])
        ref.set_data([reference[0]], [reference[1]])
        ax.set_title(f"scan {scan}")
        return [cloud, est, ref]

    with atomic(path) as tmp:
        FuncAnimation(fig, draw, frames=len(frames), blit=True).save(
            tmp, writer=PillowWriter(fps=fps)
        )
    plt.close(fig)
    return Path(path)
