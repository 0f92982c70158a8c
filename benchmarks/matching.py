"""Benchmark: scan-to-scan matching of consecutive scans, its parts, beside point-to-line ICP.

Run from the repository root: ``python benchmarks/matching.py [--pairs N]``. Writes
``benchmarks/results/matching.json`` and ``matching.md`` with the machine and the load. On the
embedded Intel log (180 beams), N consecutive pairs from the odometry-free guess (0, 0, 0):
``sensormodels.matching.match_scans`` (the reference scan's local grid, its likelihood field,
the max-pooled stack of the correlative matcher, the search and Gauss-Newton) and its parts
timed apart, and ``sensormodels.icp.point_to_line``; one thread, CPU and wall medians. The
target of the relations issue: a pair of 360-beam scans, field build included, <= 2 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import write_results
from sensormodels import matching
from sensormodels.icp import point_to_line

ROOT = Path(__file__).resolve().parents[1]


def timed(run: object) -> tuple[float, float, object]:
    """CPU and wall seconds of one call, and its result."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = run()  # type: ignore[operator]
    return time.process_time() - cpu, time.perf_counter() - wall, out


def parts(reference: sm.LaserScan, scan: sm.LaserScan) -> dict[str, float]:
    """Wall seconds of match_scans' parts, in its order and with its settings."""
    linear, resolution = 0.3, 0.02
    out = {}
    t = time.perf_counter()
    grid = matching.local_grid(reference, resolution=resolution, margin=max(1.0, 2 * linear))
    out["local grid"] = time.perf_counter() - t
    t = time.perf_counter()
    field = sm.LikelihoodFieldParams(0.95, 0.05, 0.03, reference.range_max, 0.5)
    model = sm.LikelihoodFieldModel(grid, field)
    out["likelihood field"] = time.perf_counter() - t
    t = time.perf_counter()
    depth = max(1, int(np.ceil(np.log2(2 * linear / resolution + 1))) + 1)
    matcher = matching.ScanMatcher(model, depth=min(depth, 8))
    out["matcher's stack"] = time.perf_counter() - t
    t = time.perf_counter()
    matcher.match(scan, (0.0, 0.0, 0.0), linear=linear, angular=np.radians(15))
    out["search and refinement"] = time.perf_counter() - t
    out["cells of the local grid"] = grid.width * grid.height
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=200)
    args = parser.parse_args()
    load = tuple(round(v, 2) for v in os.getloadavg())
    log = sm.read_log(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
    first = np.linspace(10, len(log) - 2, args.pairs).astype(int)
    rows: dict[str, list[float]] = {}
    for k in first:
        a, b = log.scan(int(k)), log.scan(int(k) + 1)
        for name, run in (
            ("match_scans", lambda a=a, b=b: matching.match_scans(a, b)),
            ("point-to-line ICP", lambda a=a, b=b: point_to_line(a, b)),
        ):
            cpu, wall, _ = timed(run)
            rows.setdefault(f"{name} CPU", []).append(cpu)
            rows.setdefault(f"{name} wall", []).append(wall)
        for name, value in parts(a, b).items():
            rows.setdefault(name, []).append(value)
    medians = {k: statistics.median(v) for k, v in rows.items()}
    lines = [
        f"# Scan-to-scan matching ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/matching.py --pairs {args.pairs}`: consecutive scans of the "
        f"embedded Intel log ({log.beams} beams), one thread, medians over the pairs; load "
        f"average before {load}. Target: a pair of 360-beam scans <= 2 ms, field included.",
        "",
        "| what | median |",
        "|---|---|",
    ]
    for k, v in medians.items():
        lines.append(f"| {k} | {v:,.0f} |" if "cells" in k else f"| {k} | {1000 * v:.2f} ms |")
    write_results("matching", {"pairs": args.pairs, "medians": medians, "load_before": load}, lines)


if __name__ == "__main__":
    main()
