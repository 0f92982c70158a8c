"""Benchmark: scan-to-scan matching of consecutive scans, beside point-to-line ICP and the same
match built from the library's objects.

Run from the repository root: ``python benchmarks/matching.py [--pairs N]``. Writes
``benchmarks/results/matching.json`` and ``matching.md`` with the machine and the load. N
consecutive pairs from the odometry-free guess (0, 0, 0) of the embedded Intel log (180 beams)
and, with ``../shared/data``, of the corrected FR079 log (360 beams, the target's):
``sensormodels.matching.match_scans`` (one call of the core: the reference scan's local field,
the max-pooled stack, the search and Gauss-Newton), the same match through the library's
objects (``local_grid``, ``LikelihoodFieldModel``, ``ScanMatcher``: each part timed, the way
match_scans went before 2026-12-25; the same answer), and
``sensormodels.icp.point_to_line``; one thread, CPU and wall medians; and scan-to-local-map
matching (``local_map_odometry``, its default keyframes) over 60 consecutive scans, CPU a scan.
The targets of the relations issue: a pair of 360-beam scans, field build included, and a
scan matched to its local map, each <= 2 ms.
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
    out["objects: local grid"] = time.perf_counter() - t
    t = time.perf_counter()
    field = sm.LikelihoodFieldParams(0.95, 0.05, 0.03, reference.range_max, 0.5)
    model = sm.LikelihoodFieldModel(grid, field)
    out["objects: likelihood field"] = time.perf_counter() - t
    t = time.perf_counter()
    depth = max(1, int(np.ceil(np.log2(2 * linear / resolution + 1))) + 1)
    matcher = matching.ScanMatcher(model, depth=min(depth, 8))
    out["objects: matcher's stack"] = time.perf_counter() - t
    t = time.perf_counter()
    matcher.match(scan, (0.0, 0.0, 0.0), linear=linear, angular=np.radians(15))
    out["objects: search and refinement"] = time.perf_counter() - t
    out["objects, whole"] = sum(out.values())
    out["cells of the local grid"] = grid.width * grid.height
    return out


LOGS = {
    "Intel (embedded)": ROOT / "data" / "carmen" / "intel-corrected.log.gz",
    "FR079": ROOT.parent / "shared" / "data" / "carmen" / "freiburg-079-corrected.log.gz",
}


def medians(log: sm.ScanLog, pairs: int) -> dict[str, float]:
    """Medians over ``pairs`` consecutive pairs spread along ``log``."""
    rows: dict[str, list[float]] = {}
    for k in np.linspace(10, len(log) - 2, pairs).astype(int):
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
    out = {k: statistics.median(v) for k, v in rows.items()}
    # Scan to local map: laser odometry on its default local map, over a stretch.
    stretch = log.select(np.arange(len(log) // 3, len(log) // 3 + LOCAL_SCANS))
    cpu, _, _ = timed(lambda: matching.local_map_odometry(stretch))
    out["scan to local map (default keyframes), CPU a scan"] = cpu / (LOCAL_SCANS - 1)
    return out


#: Consecutive scans of the local-map row.
LOCAL_SCANS = 61


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=200)
    args = parser.parse_args()
    load = tuple(round(v, 2) for v in os.getloadavg())
    results, beams = {}, {}
    for name, path in LOGS.items():
        if not path.exists():
            print(f"{name}: skipped, {path} not found")
            continue
        log = sm.read_log(path)
        results[name], beams[name] = medians(log, args.pairs), log.beams
    names = list(results)
    lines = [
        f"# Scan-to-scan matching ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/matching.py --pairs {args.pairs}`: consecutive scans, one thread, "
        f"medians over the pairs; load average before {load}, after "
        f"{tuple(round(v, 2) for v in os.getloadavg())}. Targets: a pair of 360-beam scans "
        "<= 2 ms, field included, and a scan matched to its local map <= 2 ms. The objects' "
        "rows: the same match built from the library's "
        "objects, part by part (the same poses, to the bit).",
        "",
        "| what | " + " | ".join(f"{n} ({beams[n]} beams)" for n in names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for key in results[names[0]]:
        cells = [results[n][key] for n in names]
        text = [f"{v:,.0f}" if "cells" in key else f"{1000 * v:.2f} ms" for v in cells]
        lines.append(f"| {key} | " + " | ".join(text) + " |")
    record = {"pairs": args.pairs, "medians": results, "load_before": load}
    write_results("matching", record, lines)


if __name__ == "__main__":
    main()
