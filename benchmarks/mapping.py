"""Benchmark: occupancy grid mapping of the Intel corrected log at 0.05 m (target < 1 s).

Run from the repository root: ``python benchmarks/mapping.py``. Prints a table of medians over
repeated runs and writes ``benchmarks/results/mapping.json`` with the machine it ran on.
"""

from __future__ import annotations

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
LOG = ROOT / "data" / "carmen" / "intel-corrected.log.gz"
REPEATS = 11


def timed(fn, repeats: int = REPEATS) -> list[float]:
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return out


def main() -> None:
    log = sm.read_log(LOG)
    rows = {
        "read log (910 scans)": timed(lambda: sm.read_log(LOG), 5),
        "build map 0.05 m (all 910 scans)": timed(lambda: sm.build_map(log, 0.05)),
        "build map 0.10 m": timed(lambda: sm.build_map(log, 0.10)),
        "end points, world frame (910 x 180)": timed(
            lambda: sm.end_points(log.ranges, log.angles, log.poses, log.sensor_pose)
        ),
    }
    particles = np.random.default_rng(0).uniform(-10, 10, (100_000, 3))
    rows["end points, one scan from 1e5 poses (1.8e7)"] = timed(
        lambda: sm.end_points(log.ranges[0], log.angles, particles), 5
    )
    grid = sm.build_map(log, 0.05).grid
    table = Table(
        title=f"sensormodels mapping benchmark ({grid.width} x {grid.height} cells at 0.05 m)"
    )
    for column in ("step", "median s", "min s", "runs"):
        table.add_column(column)
    results = {}
    for name, times in rows.items():
        med = statistics.median(times)
        table.add_row(name, f"{med:.4f}", f"{min(times):.4f}", str(len(times)))
        results[name] = {"median_s": med, "min_s": min(times), "runs": len(times)}
    info = machine()
    console = Console()
    console.print(table)
    console.print(f"machine: {info}")
    target = results["build map 0.05 m (all 910 scans)"]["median_s"]
    console.print(
        f"target: Intel map at 0.05 m under 1 s -> median {target:.3f} s: "
        f"{'met' if target < 1.0 else 'NOT met'}"
    )
    out = ROOT / "benchmarks" / "results" / "mapping.json"
    out.write_text(
        json.dumps(
            {"machine": info, "date": time.strftime("%Y-%m-%d"), "results": results}, indent=2
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
