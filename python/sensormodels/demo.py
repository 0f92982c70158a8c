"""``sensormodels demo``: the chain so far, on the real data embedded in the repository.

Reads the Intel Research Lab corrected log, builds its occupancy grid from the corrected poses
([PR] Table 9.1), writes the map (map_server yaml + pgm) and a picture of it with a few scans
drawn at their poses, and prints what it did.
"""

from __future__ import annotations

import time
from pathlib import Path

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from .io.log import read_log
from .mapping import build_map
from .plot import save_map_picture

INTEL_LOG = Path("carmen") / "intel-corrected.log.gz"


def find_data(data: Path | None) -> Path:
    """The data directory: ``data`` if given, else ``./data``, else the source checkout's."""
    candidates = (
        [data]
        if data is not None
        else [
            Path.cwd() / "data",
            Path(__file__).resolve().parents[2] / "data",
        ]
    )
    for candidate in candidates:
        if candidate is not None and (candidate / INTEL_LOG).is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(
        f"--data: no {INTEL_LOG} under {tried}; run from the repository root or pass --data"
    )


def run_demo(out: Path, data: Path | None = None, resolution: float = 0.05) -> int:
    """Run the demo, writing into ``out``; returns the exit status."""
    console = Console()
    data_dir = find_data(data)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[str, str]] = []

    start = time.perf_counter()
    log = read_log(data_dir / INTEL_LOG)
    rows.append(
        ("log", f"{log.source}: {len(log)} scans x {log.beams} beams, poses {log.pose_kind}")
    )
    rows.append(
        ("skipped records", ", ".join(f"{k}: {v}" for k, v in log.skipped.items()) or "none")
    )

    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("mapping the Intel lab", total=len(log))
        t0 = time.perf_counter()
        result = build_map(log, resolution, progress=lambda d, _t: bar.update(task, completed=d))
        map_seconds = time.perf_counter() - t0
    grid = result.grid
    counts = grid.counts()
    rows.append(
        ("map", f"{grid.width} x {grid.height} cells at {resolution} m in {map_seconds:.2f} s")
    )
    rows.append(
        (
            "cells",
            f"free {counts['free']}, occupied {counts['occupied']}, unknown {counts['unknown']}",
        )
    )
    rows.append(
        ("beams", f"{result.hits} hits, {result.cleared} clearing only, {result.skipped} skipped")
    )

    yaml_path = grid.to_yaml(out / "intel_map.yaml")
    rows.append(("map files", f"{yaml_path}, {yaml_path.with_suffix('.pgm')}"))
    picture = save_map_picture(grid, out / "intel_map.png", log=log, scans=[0, 300, 600, 900])
    rows.append(("picture", f"{picture} (trajectory and scans 0, 300, 600, 900)"))
    rows.append(("total time", f"{time.perf_counter() - start:.2f} s"))

    table = Table(title="sensormodels demo", show_header=False)
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
    return 0
