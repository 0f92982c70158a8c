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
Then, in a child process with a pool of one thread and one of two (the core's field and stack
are built by rows on the pool): match_scans' wall time, and laser odometry over 1,000 scans of
each raw benchmark log (where ../shared/data has it), CPU and wall a scan. The targets of the
relations issue: a pair of 360-beam scans, field build included, and a scan matched to its
local map, each <= 2 ms on the 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("RAYON_NUM_THREADS", "1")  # a child's pool: in_pool sets it

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import in_pool, write_results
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
    # Scan to local map on a corrected log's scans, 0.1-1 m apart: each becomes a keyframe.
    stretch = log.select(np.arange(len(log) // 3, len(log) // 3 + LOCAL_SCANS))
    cpu, _, _ = timed(lambda: matching.local_map_odometry(stretch))
    out["scan to local map, every scan a keyframe, CPU a scan"] = cpu / (LOCAL_SCANS - 1)
    return out


#: Consecutive scans of the corrected logs' local-map row.
LOCAL_SCANS = 61
#: The raw logs the local-map rows run on (every scan, as a robot records them) and the scans.
RAW = {
    "Intel (embedded)": ROOT.parent / "shared" / "data" / "slam-benchmark" / "intel.clf.gz",
    "FR079": ROOT.parent / "shared" / "data" / "slam-benchmark" / "fr079.clf.gz",
}
RAW_SCANS = 1000


def threaded(log: sm.ScanLog, raw: sm.ScanLog | None, pairs: int) -> dict[str, float]:
    """Wall seconds with the threads of this process's pool: match_scans over the pairs
    (median) and laser odometry a raw scan over ``RAW_SCANS`` of them (keyframes' fields
    included)."""
    walls = []
    for k in np.linspace(10, len(log) - 2, pairs).astype(int):
        a, b = log.scan(int(k)), log.scan(int(k) + 1)
        walls.append(timed(lambda a=a, b=b: matching.match_scans(a, b))[1])
    out = {"match_scans wall": statistics.median(walls)}
    if raw is not None:
        stretch = raw.select(np.arange(len(raw) // 3, len(raw) // 3 + RAW_SCANS))
        cpu, wall, _ = timed(lambda: matching.local_map_odometry(stretch))
        out["scan to local map (raw log), CPU a scan"] = cpu / RAW_SCANS
        out["scan to local map (raw log), wall a scan"] = wall / RAW_SCANS
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--threads", type=int, help=argparse.SUPPRESS)  # the child's
    args = parser.parse_args()
    if args.threads is not None:  # a child with a pool of --threads: its rows as JSON
        logs = {n: p for n, p in LOGS.items() if p.exists()}
        rows = {}
        for name, path in logs.items():
            raw = sm.read_log(RAW[name]) if RAW[name].exists() else None
            rows[name] = threaded(sm.read_log(path), raw, args.pairs)
        print(json.dumps(rows))
        return
    load = tuple(round(v, 2) for v in os.getloadavg())
    results, beams = {}, {}
    for name, path in LOGS.items():
        if not path.exists():
            print(f"{name}: skipped, {path} not found")
            continue
        log = sm.read_log(path)
        results[name], beams[name] = medians(log, args.pairs), log.beams
    for threads in (1, 2):
        for name, rows in in_child(threads, args.pairs).items():
            results[name] |= {f"{key}, {threads} thread{'s' * (threads > 1)}": v
                              for key, v in rows.items()}  # fmt: skip
    names = list(results)
    lines = [
        f"# Scan-to-scan matching ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/matching.py --pairs {args.pairs}`: consecutive scans, one thread "
        "but where a row says two, medians over the pairs; load average before "
        f"{load}, after {tuple(round(v, 2) for v in os.getloadavg())}. Targets: a pair of "
        "360-beam scans <= 2 ms, field included, and a scan matched to its local map <= 2 ms, "
        "on the 2 cores. The objects' rows: the same match built from the library's objects, "
        "part by part (the same poses, to the bit). The raw-log rows: laser odometry "
        f"(`local_map_odometry`, its default keyframes) over {RAW_SCANS} consecutive scans of "
        "the raw benchmark log (../shared/data/slam-benchmark), every scan as the robot "
        "recorded it, the keyframes' fields included; the corrected logs' scans are 0.1-1 m "
        "apart, so each of them becomes a keyframe.",
        "",
        "| what | " + " | ".join(f"{n} ({beams[n]} beams)" for n in names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for key in dict.fromkeys(k for n in names for k in results[n]):
        cells = [results[n].get(key) for n in names]
        text = [
            "-" if v is None else f"{v:,.0f}" if "cells" in key else f"{1000 * v:.2f} ms"
            for v in cells
        ]
        lines.append(f"| {key} | " + " | ".join(text) + " |")
    record = {"pairs": args.pairs, "medians": results, "load_before": load}
    write_results("matching", record, lines)


def in_child(threads: int, pairs: int) -> dict[str, dict[str, float]]:
    """:func:`threaded`'s rows from a process whose pool has ``threads`` threads (a pool's size
    is fixed at its first use)."""
    args = ("--pairs", str(pairs), "--threads", str(threads))
    rows: dict[str, dict[str, float]] = in_pool(__file__, threads, *args)
    return rows


if __name__ == "__main__":
    main()
