"""Benchmark: one Monte Carlo localization update (prediction, likelihood-field weighting,
resampling when due) of 5,000 particles x 60 beams on the embedded Intel log, beside the same
weighting by nav2_amcl's likelihood field scoring reproduced, in the same run.

Run from the repository root: ``python benchmarks/localization.py``. Writes
``benchmarks/results/localization.json`` and ``.md`` with the machine.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, median_seconds
from sensormodels.localization import MonteCarloLocalization

ROOT = Path(__file__).resolve().parents[1]
TARGET = "target: one update of 5,000 particles x 60 beams <= 1 ms on 2 cores"


def main() -> None:
    console = Console()
    log = sm.read_log(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
    grid = sm.build_map(log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 5000, rng=0)
    mcl.initialize(log.poses[100], np.diag([0.1, 0.1, 0.05]) ** 2)
    motion = log.odometry_motion()
    times = []
    for k in range(101, 400):
        start = time.perf_counter()
        mcl.predict(motion[k])
        mcl.update(log.scan(k))
        times.append(time.perf_counter() - start)
    update = float(np.median(times))
    scan = log.scan(400)
    ours = median_seconds(lambda: model.log_likelihood(scan, mcl.particles, max_beams=60), 200)
    nav2 = median_seconds(lambda: model.nav2_weights(scan, mcl.particles, max_beams=60), 50)
    rows = [
        ("MCL update: predict + weight + resample (sensormodels)", update * 1e3),
        ("weighting only, sensormodels likelihood field", ours * 1e3),
        ("weighting only, nav2 mode (p = 1 + sum pz^3)", nav2 * 1e3),
    ]
    lines = [
        f"# Localization benchmark ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/localization.py`; machine: {machine()}",
        "",
        TARGET,
        "",
        "| case | ms (median) |",
        "|---|---|",
        *[f"| {name} | {ms:.3f} |" for name, ms in rows],
    ]
    for name, ms in rows:
        console.print(f"{name}: {ms:.3f} ms")
    out = ROOT / "benchmarks" / "results"
    (out / "localization.json").write_text(
        json.dumps({"machine": machine(), "rows": [{"case": n, "ms": m} for n, m in rows]})
    )
    (out / "localization.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
