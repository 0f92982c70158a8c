"""Benchmark: feature extraction (lines, corners, doors; [PR] 6.6) of one 360-beam scan.

Run from the repository root: ``python benchmarks/features.py``. Writes
``benchmarks/results/features.json`` and ``.md``. The scans are real: the embedded Intel log's
180-beam scans resampled to 360 beams over the same 180 degrees (each beam twice as dense,
linear interpolation between neighbours, no-return kept), so that the work is a real 360-beam
scan's. No peer library is installed here to run beside it (the ROS laser_line_extraction
package is C++ without Python bindings), so the table gives the absolute time only.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, write_results
from sensormodels.features import extract_features

ROOT = Path(__file__).resolve().parents[1]
TARGET = "target: <= 0.2 ms a 360-beam scan"


def dense(scan: sm.LaserScan) -> sm.LaserScan:
    """The scan at twice the beams over the same field of view."""
    k = np.arange(2 * len(scan.ranges) - 1) / 2
    lo, hi = np.floor(k).astype(int), np.ceil(k).astype(int)
    a, b = scan.ranges[lo], scan.ranges[hi]
    r = np.where(np.isfinite(a) & np.isfinite(b), 0.5 * (a + b), np.inf)
    r = np.append(r, scan.ranges[-1])
    return sm.LaserScan(r, scan.angle_min, scan.angle_increment / 2, scan.range_min, scan.range_max)


def main() -> None:
    log = sm.read_log(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
    scans = [dense(log.scan(i)) for i in range(0, len(log), 5)]
    assert all(len(s.ranges) == 360 for s in scans)
    load = os.getloadavg()
    per_scan = []
    for _ in range(5):
        start = time.perf_counter()
        for s in scans:
            extract_features(s)
        per_scan.append((time.perf_counter() - start) / len(scans))
    cpu0 = time.process_time()
    for s in scans:
        extract_features(s)
    cpu = (time.process_time() - cpu0) / len(scans)
    counts = np.array([list(extract_features(s).counts().values()) for s in scans])
    ms = float(np.median(per_scan)) * 1e3
    result = {
        "load_before": load,
        "target": TARGET,
        "scans": len(scans),
        "ms_per_scan": ms,
        "cpu_ms_per_scan": cpu * 1e3,
        "mean_lines_corners_doors": counts.mean(axis=0).tolist(),
    }
    after = os.getloadavg()
    m = result["mean_lines_corners_doors"]
    lines = [
        "# Feature extraction benchmark",
        "",
        f"`python benchmarks/features.py` on {machine()}; load average before "
        f"{load[0]:.2f}, after {after[0]:.2f}. {len(scans)} real Intel scans at "
        f"360 beams, medians of 5 passes, the Python call included. {TARGET}.",
        "",
        "| ms a scan (wall) | CPU ms a scan | lines | corners | doors (mean a scan) |",
        "|---|---|---|---|---|",
        f"| {ms:.3f} | {cpu * 1e3:.3f} | {m[0]:.1f} | {m[1]:.1f} | {m[2]:.2f} |",
    ]
    write_results("features", result, lines)


if __name__ == "__main__":
    main()
