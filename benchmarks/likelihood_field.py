"""Benchmark: the likelihood field model's scoring, field build and scan matching, with nav2's
likelihood field scoring side by side.

Run from the repository root: ``python benchmarks/likelihood_field.py [--quick]``. Prints a table
and writes ``benchmarks/results/likelihood_field.json`` and ``.md`` with the machine.

- Scoring 10,000 poses x 360 beams on basement_hallways_5cm: a cloud of 0.3 m / 0.2 rad (std)
  around a free pose, and a cloud uniform over the map; the project's kernel (AVX-512 / AVX2 /
  scalar, chosen at run time) and nav2_amcl's scoring reproduced (``nav2_weights``, all 360
  beams) in the same run.
- Building the field for the 1200 x 1200 map.
- Scan-to-map matching of a 360-beam scan simulated at a free pose, from a guess 0.3 m and
  10 deg off, in a +-0.5 m, +-20 deg window (branch and bound, then Gauss-Newton).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, median_seconds
from sensormodels.matching import ScanMatcher

ROOT = Path(__file__).resolve().parents[1]
TARGETS = (
    "targets: scoring (local cloud) >= 1,500 M particle-beams/s; field build <= 30 ms; "
    "scan-to-map match <= 5 ms"
)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="1,000 poses, 3 runs")
    args = parser.parse_args()
    repeats, n = (3, 1000) if args.quick else (9, 10_000)
    console = Console()
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "basement_hallways_5cm.yaml")
    r = 25.0
    build = median_seconds(
        lambda: sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, r)), repeats
    )
    model = sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, r))
    rng = np.random.default_rng(0)
    x0, y0, _ = grid.origin
    free = np.argwhere(grid.state == sm.CellState.FREE)
    row, col = free[len(free) // 2]
    centre = np.array([x0 + (col + 0.5) * grid.resolution, y0 + (row + 0.5) * grid.resolution, 0.3])
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    caster = sm.RayCaster(grid, "exact", max_range=r)
    ranges = caster.cast(centre[None], angles)[0] + rng.normal(0, 0.02, 360)
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=r)
    clouds = {
        "0.3 m / 0.2 rad cloud": centre + rng.normal(0, 1, (n, 3)) * [0.3, 0.3, 0.2],
        "uniform over the map": np.column_stack(
            [
                x0 + rng.uniform(0, grid.width * grid.resolution, n),
                y0 + rng.uniform(0, grid.height * grid.resolution, n),
                rng.uniform(-np.pi, np.pi, n),
            ]
        ),
    }
    rows = [{"case": "field build, 1200 x 1200", "ms": build * 1e3}]
    for name, poses in clouds.items():
        model.log_likelihood(scan, poses[:10])
        ours = median_seconds(lambda p=poses: model.log_likelihood(scan, p), repeats)
        nav2 = median_seconds(lambda p=poses: model.nav2_weights(scan, p, max_beams=360), repeats)
        for label, seconds in (("sensormodels", ours), ("nav2 mode", nav2)):
            rows.append(
                {
                    "case": f"scoring {n} poses x 360 beams, {name}, {label}",
                    "ms": seconds * 1e3,
                    "m_per_s": n * 360 / seconds / 1e6,
                }
            )
    matcher_start = time.perf_counter()
    matcher = ScanMatcher(model)
    stack = time.perf_counter() - matcher_start
    guess = centre + np.array([0.3 * np.cos(1.0), 0.3 * np.sin(1.0), np.radians(10)])
    matched = matcher.match(scan, guess, linear=0.5, angular=np.radians(20))
    seconds = median_seconds(
        lambda: matcher.match(scan, guess, linear=0.5, angular=np.radians(20)), repeats
    )
    err = sm.relative(centre, matched.pose)
    rows.append({"case": "matcher stack build (once per map)", "ms": stack * 1e3})
    rows.append(
        {
            "case": "scan-to-map match, 360 beams, +-0.5 m, +-20 deg "
            f"(error {np.hypot(err[0], err[1]) * 100:.2f} cm, {np.degrees(abs(err[2])):.3f} deg, "
            f"{matched.candidates} candidates)",
            "ms": seconds * 1e3,
        }
    )
    table = Table(title="likelihood field (median of runs)")
    for c in ("case", "ms", "M particle-beams/s"):
        table.add_column(c)
    lines = [
        f"# Likelihood field benchmark ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/likelihood_field.py`; machine: {machine()}",
        "",
        TARGETS,
        "",
        "| case | ms | M particle-beams/s |",
        "|---|---|---|",
    ]
    for row_ in rows:
        cells = [row_["case"], f"{row_['ms']:.2f}", f"{row_.get('m_per_s', float('nan')):.0f}"]
        cells[2] = "" if "m_per_s" not in row_ else cells[2]
        table.add_row(*cells)
        lines.append("| " + " | ".join(cells) + " |")
    console.print(table)
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "likelihood_field.json").write_text(
        json.dumps({"machine": machine(), "rows": rows}, indent=1)
    )
    (out / "likelihood_field.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
