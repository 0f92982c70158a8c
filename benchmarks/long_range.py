"""Long-range lasers: the cost of a scan-to-scan pair against the laser's range, with and
without matching's reach (``sensormodels.matching.MATCH_RANGE``), the accuracy the reach keeps,
and the cost of a beam-model localization update on a 360-beam log.

Run from the repository root: ``python benchmarks/long_range.py [--pairs 150]``. Logs: the
embedded Intel log, and from ../shared/data (skipped, saying so, where absent) ACES (a 50 m
laser: its readings reach 49.9 m, 3 % beyond 20 m), FR079 (360 beams) and CSAIL. Writes
``benchmarks/results/long_range.{md,json}``. Times are CPU seconds of this process (one
thread: ``RAYON_NUM_THREADS=1``), medians over the pairs or updates; the load is recorded.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ["RAYON_NUM_THREADS"] = "1"

import numpy as np

import sensormodels as sm
from sensormodels.evaluation.matching import evaluate_scan_to_scan
from sensormodels.localization import MonteCarloLocalization
from sensormodels.mapping import build_map
from sensormodels.matching import MATCH_RANGE, local_grid, match_scans, odometry_guess, within
from sensormodels.scan import spread

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import write_results

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "carmen"
LOGS = {
    "Intel": ROOT / "data" / "carmen" / "intel-corrected.log.gz",
    "ACES": SHARED / "aces-corrected.log.gz",
    "FR079": SHARED / "freiburg-079-corrected.log.gz",
    "CSAIL": SHARED / "csail-corrected.log.gz",
}
REACHES = (None, 20.0, 15.0, 10.0)
#: The beam model's casters and densities timed (the table: :meth:`BeamParams.table`).
CASTERS = (("marching", "exact"), ("cddt", "exact"), ("cddt", "table"))


def pair_costs(log: sm.ScanLog, pairs: int, reach: float | None) -> dict[str, float]:
    """Median and p95 CPU ms of a pair (the local grid's build included) and the local grid's
    cells, over ``pairs`` consecutive pairs spread along the log."""
    motion = log.odometry_motion()
    chosen, _ = spread(np.arange(1, len(log)), pairs)
    times, cells = [], []
    for k in chosen:
        before, after = log.scan(int(k) - 1), log.scan(int(k))
        shown = before if reach is None else within(before, reach)
        grid = local_grid(shown, log.sensor_pose, 0.02, margin=1.0)
        cells.append(grid.width * grid.height)
        start = time.process_time()
        match_scans(before, after, odometry_guess(motion, k), log.sensor_pose, max_range=reach)
        times.append(1e3 * (time.process_time() - start))
    return {
        "ms_median": statistics.median(times),
        "ms_p95": float(np.percentile(times, 95)),
        "cells_median": float(np.median(cells)),
        "cells_max": float(max(cells)),
    }


def accuracy(log: sm.ScanLog, pairs: int, reach: float | None) -> dict[str, float]:
    """Scan-to-scan errors against the reference poses (cm, degrees) at ``reach``."""
    r = evaluate_scan_to_scan(log, pairs=pairs, max_range=reach)
    t, a = r["translation_error_m"], r["rotation_error_rad"]
    return {
        "t_median_cm": 100 * t["median"],
        "t_p95_cm": 100 * t["p95"],
        "rot_median_deg": float(np.degrees(a["median"])),
    }


def beam_update(log: sm.ScanLog, caster: str, density: str, max_beams: int | None) -> float:
    """Median CPU ms of one update (prediction, beam-model weighting, resampling when due) of
    5,000 particles tracking the log, its beams thinned to ``max_beams``."""
    grid = build_map(log, 0.05).grid
    params = sm.BeamParams(0.8, 0.1, 0.02, 0.08, 0.06, 0.1, log.range_max)
    caster_ = sm.RayCaster(grid, caster, max_range=log.range_max)
    mcl = MonteCarloLocalization(
        grid,
        sm.BeamModel(params, caster_, density=density),
        sm.OdometryMotionModel(),
        5000,
        rng=0,
        max_beams=max_beams,
        sensor_pose=log.sensor_pose,
    )
    mcl.initialize(log.poses[100], np.diag([0.1, 0.1, 0.05]) ** 2)
    motion = log.odometry_motion()
    times = []
    for k in range(101, 161):
        start = time.process_time()
        if np.isfinite(motion[k]).all():
            mcl.predict(motion[k])
        mcl.update(log.scan(k))
        times.append(1e3 * (time.process_time() - start))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=150)
    args = parser.parse_args()
    load = tuple(round(v, 2) for v in os.getloadavg())
    present = {n: p for n, p in LOGS.items() if p.exists()}
    missing = sorted(set(LOGS) - set(present))
    logs = {n: sm.read_log(p) for n, p in present.items()}
    costs, errors, updates = {}, {}, {}
    for n, log in logs.items():
        costs[n] = {str(r): pair_costs(log, args.pairs, r) for r in (None, MATCH_RANGE)}
        errors[n] = {str(r): accuracy(log, args.pairs, r) for r in REACHES}
        if log.beams >= 360:
            runs = [(c, d, b) for c, d in CASTERS for b in (60, None)]
            updates[n] = {
                f"{c}, {d} density, {b or 'all'} beams": beam_update(log, c, d, b)
                for c, d, b in runs
            }
    lines = report(costs, errors, updates, logs, load, missing, args.pairs)
    result = {"load_before": load, "pairs": costs, "accuracy": errors, "beam_updates": updates}
    write_results("long_range", result, lines)


def shown(reach: str) -> str:
    return "none" if reach == "None" else f"{float(reach):g} m"


def pair_table(costs: dict, logs: dict) -> list[str]:
    lines = [
        "| log | longest reading | reach | ms a pair, median | p95 | grid cells, median | max |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, by in costs.items():
        top = float(np.nanmax(np.where(np.isfinite(logs[n].ranges), logs[n].ranges, np.nan)))
        for reach, c in by.items():
            lines.append(
                f"| {n} | {top:.1f} m | {shown(reach)} | {c['ms_median']:.1f} | "
                f"{c['ms_p95']:.1f} | {c['cells_median'] / 1e6:.2f} M | "
                f"{c['cells_max'] / 1e6:.2f} M |"
            )
    medians = {n: by[str(MATCH_RANGE)]["ms_median"] for n, by in costs.items()}
    if len(medians) > 1:
        ratio = max(medians.values()) / min(medians.values())
        each = ", ".join(f"{n} {v:.1f} ms" for n, v in medians.items())
        lines += [
            "",
            f"At the reach the dearest log's median pair costs {ratio:.2f}x the "
            f"cheapest's ({each}).",
        ]
    return lines


def accuracy_table(errors: dict) -> list[str]:
    lines = [
        "| log | reach | translation median, cm | p95, cm | rotation median, deg |",
        "|---|---|---|---|---|",
    ]
    for n, by in errors.items():
        for r, e in by.items():
            lines.append(
                f"| {n} | {shown(r)} | {e['t_median_cm']:.2f} | {e['t_p95_cm']:.2f} | "
                f"{e['rot_median_deg']:.3f} |"
            )
    return lines


def report(costs, errors, updates, logs, load, missing, pairs) -> list[str]:
    absent = f" Logs absent here (skipped): {', '.join(missing)}." if missing else ""
    lines = [
        "# Long-range lasers: the cost of a scan-to-scan pair and of a beam-model update",
        "",
        f"`python benchmarks/long_range.py --pairs {pairs}` ({time.strftime('%Y-%m-%d')}), one "
        f"thread, CPU time, {pairs} pairs spread along each log; load before {load}.{absent}",
        "",
        f"## Scan-to-scan, a pair: without a reach and at matching's ({MATCH_RANGE:g} m)",
        "",
        *pair_table(costs, logs),
        "",
        "## What the reach keeps: scan-to-scan errors against the reference poses",
        "",
        *accuracy_table(errors),
        "",
        "## Beam-model localization, one update of 5,000 particles (tracking)",
        "",
        "| log | beams | caster, density, beams scored | ms an update, median |",
        "|---|---|---|---|",
    ]
    for n, by in updates.items():
        lines += [f"| {n} | {logs[n].beams} | {what} | {ms:.1f} |" for what, ms in by.items()]
    return lines


if __name__ == "__main__":
    main()
