"""Benchmark: ray casting methods on real maps, with range_libc's query sets.

Run from the repository root: ``python benchmarks/raycast.py [--quick]``. Prints one table
(method, map, build s, memory MB, million rays/s for three query sets, accuracy against exact)
and writes ``benchmarks/results/raycast.json`` and ``raycast.md`` with the machine it ran on.

Query sets (as range_libc's benchmarks): 1e6 uniform random (x, y, theta) over the whole map,
1e6 uniform over free cells, and the grid set (every 10th cell, 40 headings). Max range 500 cells.
Speeds are medians of repeated runs from Python (the machine is shared and noisy). Scale rows
build each method on range_libc's tiled maps (``../shared/data/maps``, skipped when absent).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine

ROOT = Path(__file__).resolve().parents[1]
MAPS = ["basement_hallways_5cm", "willow-full-0.05", "synthetic.map"]
SCALE_MAPS = ["huge_map", "gigantic_map"]
SHARED_MAPS = ROOT.parent / "shared" / "data" / "maps"
MAX_RANGE_CELLS = 500
TARGETS = (
    "targets (basement, whole map): within-one-cell method >= 30 M/s, lut >= 60 M/s, "
    "lut build <= 2 s, distance transform <= 20 ms"
)


def query_sets(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    x0, y0, _ = grid.origin
    res = grid.resolution
    whole = np.column_stack(
        [
            x0 + rng.uniform(0, grid.width * res, n),
            y0 + rng.uniform(0, grid.height * res, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
    free = np.argwhere(grid.state == sm.CellState.FREE)
    pick = free[rng.integers(0, len(free), n)]
    free_rays = np.column_stack(
        [
            x0 + (pick[:, 1] + rng.uniform(0, 1, n)) * res,
            y0 + (pick[:, 0] + rng.uniform(0, 1, n)) * res,
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
    cols, rows = np.meshgrid(np.arange(0, grid.width, 10), np.arange(0, grid.height, 10))
    headings = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    cx = np.repeat(x0 + (cols.ravel() + 0.5) * res, 40)
    cy = np.repeat(y0 + (rows.ravel() + 0.5) * res, 40)
    grid_rays = np.column_stack([cx, cy, np.tile(headings, cols.size)])
    return {"whole": whole, "free": free_rays, "grid": grid_rays}


def rate(caster: sm.RayCaster, rays: np.ndarray, repeats: int) -> float:
    caster.cast_rays(rays[:1000])
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        caster.cast_rays(rays)
        times.append(time.perf_counter() - start)
    return len(rays) / statistics.median(times) / 1e6


def build(grid: sm.OccupancyGrid, method: str, **kw: object) -> tuple[sm.RayCaster | str, float]:
    start = time.perf_counter()
    try:
        caster = sm.RayCaster(grid, method, max_range=MAX_RANGE_CELLS * grid.resolution, **kw)  # type: ignore[arg-type]
    except sm.InvalidArgumentError as exc:
        return f"refused: {exc}", time.perf_counter() - start
    return caster, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "--quick", action="store_true", help="1e5 rays a set, 3 runs, no scale rows"
    )
    args = parser.parse_args()
    n, repeats = (100_000, 3) if args.quick else (1_000_000, 5)
    rng = np.random.default_rng(0)
    console = Console()
    rows = []
    for name in MAPS:
        grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{name}.yaml")
        sets = query_sets(grid, n, rng)
        dt_times = []
        for _ in range(11):
            start = time.perf_counter()
            sm.distance_transform(grid)
            dt_times.append(time.perf_counter() - start)
        rows.append(
            {
                "method": "distance transform",
                "map": name,
                "build_s": statistics.median(dt_times),
                "memory_mb": grid.width * grid.height * 4 / 1e6,
            }
        )
        reference = None
        for method in sm.raycast.METHODS:
            caster, seconds = build(grid, method)
            assert isinstance(caster, sm.RayCaster), caster
            speeds = {k: rate(caster, rays, repeats) for k, rays in sets.items()}
            ranges = caster.cast_rays(sets["free"])
            if method == "exact":
                reference = ranges
            err = np.abs(ranges - reference) / grid.resolution
            rows.append(
                {
                    "method": method,
                    "map": name,
                    "build_s": seconds,
                    "memory_mb": caster.nbytes / 1e6,
                    **{f"{k}_mrays_s": v for k, v in speeds.items()},
                    "mean_err_cells": float(err.mean()),
                    "max_err_cells": float(err.max()),
                    "within_one_cell": float(np.mean(err <= 1.0)),
                }
            )
            console.print(f"{name} {method}: build {seconds:.2f} s, {speeds}")
    if not args.quick:
        for name in SCALE_MAPS:
            path = SHARED_MAPS / f"{name}.png"
            if not path.exists():
                console.print(f"{path} absent: scale row skipped")
                continue
            yaml_path = Path("/tmp") / f"sensormodels-bench-{name}.yaml"
            yaml_path.write_text(
                f"image: {path}\nresolution: 0.05\norigin: [0, 0, 0]\n"
                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
            )
            grid = sm.OccupancyGrid.from_yaml(yaml_path)
            label = f"{name} ({grid.width}x{grid.height})"
            for method in sm.raycast.METHODS:
                if method == "lut":
                    need = sm.lut_memory(grid, theta_bins=120) / 1e6
                    console.print(f"{label} lut would need {need:.0f} MB")
                caster, seconds = build(grid, method)
                rows.append(
                    {
                        "method": method,
                        "map": label,
                        "build_s": seconds,
                        "memory_mb": caster.nbytes / 1e6
                        if isinstance(caster, sm.RayCaster)
                        else None,
                        "note": caster if isinstance(caster, str) else "",
                    }
                )
                del caster
    report(rows, console, n)


def report(rows: list[dict], console: Console, n: int) -> None:
    table = Table(
        title=f"ray casting, max range {MAX_RANGE_CELLS} cells, {n:.0e} rays a set "
        "(M rays/s, median)"
    )
    columns = [
        "method",
        "map",
        "build s",
        "MB",
        "whole",
        "free",
        "grid",
        "mean err",
        "max err",
        "<= 1 cell",
    ]
    for c in columns:
        table.add_column(c)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]

    def fmt(v: object, spec: str) -> str:
        return "" if v is None else format(v, spec)

    for r in rows:
        cells = [
            r["method"],
            r["map"],
            fmt(r.get("build_s"), ".3f"),
            fmt(r.get("memory_mb"), ".1f"),
            fmt(r.get("whole_mrays_s"), ".1f"),
            fmt(r.get("free_mrays_s"), ".1f"),
            fmt(r.get("grid_mrays_s"), ".1f"),
            fmt(r.get("mean_err_cells"), ".3f"),
            fmt(r.get("max_err_cells"), ".1f"),
            fmt(r.get("within_one_cell"), ".3f"),
        ]
        if r.get("note"):
            cells[-1] = r["note"][:60]
        table.add_row(*cells)
        lines.append("| " + " | ".join(cells) + " |")
    info = machine()
    console.print(table)
    console.print(f"machine: {info}")
    console.print(TARGETS)
    out = ROOT / "benchmarks" / "results"
    (out / "raycast.json").write_text(
        json.dumps(
            {"machine": info, "date": time.strftime("%Y-%m-%d"), "rays_per_set": n, "rows": rows},
            indent=2,
        )
        + "\n"
    )
    (out / "raycast.md").write_text(
        f"# Ray casting benchmark ({time.strftime('%Y-%m-%d')})\n\n`python benchmarks/raycast.py`; "
        f"machine: {info}\n\nErrors are against `exact`, in cells, on the free-cell set. "
        f"{TARGETS}.\n\n" + "\n".join(lines) + "\n"
    )


if __name__ == "__main__":
    main()
