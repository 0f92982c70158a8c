"""Benchmark: the beam model's EM fit and its fused scoring of poses, with nav2's scoring.

Run from the repository root: ``python benchmarks/beam.py [--quick]``. Prints two tables and
writes ``benchmarks/results/beam.json`` and ``beam.md`` with the machine it ran on.

- EM on 1e6 beams sampled from a known model (z* uniform on [0.5, 20] m, max range 25 m, the
  recovery test's data), SQUAREM-accelerated (the default) and plain; and on the held-out fit
  scans of the Freiburg 079 log when ``../shared/data`` is present.
- Scoring 10,000 poses x 360 beams on basement_hallways_5cm in range_libc's scenario: poses
  uniform over the map, 360 bearings over the full circle, max range 500 cells (25 m); the scan
  is simulated at a free pose with the model's noise. Every caster with the exact density and
  with the precomputed table, side by side with nav2_amcl's beam scoring reproduced
  (``BeamModel.nav2_weights``: bresenham ranges, unnormalised terms, ``1 + sum pz^3``; it scores
  nav2's default 60 beams, so its rate counts those). Each caster's expected ranges at the
  benchmark's poses are compared with exact's in the same run: the share within one cell and
  the largest error (the target asks for a caster within one cell of exact).

Speeds are medians of repeated runs (the machine is shared and noisy).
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
from sensormodels import learning
from sensormodels.evaluation.held_out import held_out_split
from sensormodels.models.beam import fit_beam_em

ROOT = Path(__file__).resolve().parents[1]
FR079 = ROOT.parent / "shared" / "data" / "carmen" / "freiburg-079-corrected.log.gz"
TRUE = sm.BeamParams(0.7, 0.1, 0.05, 0.15, sigma_hit=0.2, lambda_short=0.5, max_range=25.0)
TARGETS = (
    "targets: EM on 1e6 beams <= 0.5 s; scoring 10,000 poses x 360 beams >= 80 M/s with a "
    "caster within one cell of exact (exact, marching), >= 600 M/s with lut"
)


def em_rows(repeats: int, console: Console) -> list[dict]:
    rng = np.random.default_rng(0)
    z_exp = rng.uniform(0.5, 20.0, 1_000_000)
    z = TRUE.sample(z_exp, rng)
    cases = [("sampled, SQUAREM", z, z_exp, True), ("sampled, plain EM", z, z_exp, False)]
    if FR079.is_file():
        log = sm.io.log.read_log(FR079)
        map_scans, fit_scans, _ = held_out_split(len(log))
        grid = sm.mapping.build_map(log.select(map_scans), 0.05).grid
        data = learning.beam_data(log, grid, fit_scans)
        cases.append(("FR079 fit scans, SQUAREM", data.z, data.z_exp, True))
    rows = []
    for name, zz, ee, accelerate in cases:
        max_range = 25.0 if "sampled" in name else float(np.max(ee))
        result = fit_beam_em(zz, ee, max_range, accelerate=accelerate)
        seconds = median_seconds(
            lambda zz=zz, ee=ee, r=max_range, a=accelerate: fit_beam_em(zz, ee, r, accelerate=a),
            repeats if accelerate else 1,
        )
        rows.append(
            {
                "data": name,
                "beams": int(zz.size),
                "seconds": seconds,
                "iterations": result.iterations,
                "log_likelihood_per_beam": result.log_likelihood_per_beam,
            }
        )
        console.print(f"EM {name}: {seconds:.3f} s, {result.iterations} iterations")
    return rows


def scoring_rows(repeats: int, poses_n: int, console: Console) -> list[dict]:
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "basement_hallways_5cm.yaml")
    r = 500 * grid.resolution
    model = sm.BeamParams(0.8, 0.1, 0.05, 0.05, sigma_hit=0.1, lambda_short=0.5, max_range=r)
    rng = np.random.default_rng(1)
    x0, y0, _ = grid.origin
    poses = np.column_stack(
        [
            x0 + rng.uniform(0, grid.width * grid.resolution, poses_n),
            y0 + rng.uniform(0, grid.height * grid.resolution, poses_n),
            rng.uniform(-np.pi, np.pi, poses_n),
        ]
    )
    free = np.argwhere(grid.state == sm.CellState.FREE)[rng.integers(0, 10**6) % 100_000]
    at = [[x0 + (free[1] + 0.5) * grid.resolution, y0 + (free[0] + 0.5) * grid.resolution, 0.3]]
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    exact = sm.RayCaster(grid, "exact", max_range=r)
    ranges = model.sample(exact.cast(at, angles)[0], rng)
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=r)
    rows = []
    want = exact.cast(poses, angles)
    for method in ("exact", "marching", "cddt", "pcddt", "lut"):
        start = time.perf_counter()
        options = {"theta_bins": 360} if method == "lut" else {}
        caster = exact if method == "exact" else sm.RayCaster(grid, method, max_range=r, **options)
        build = time.perf_counter() - start
        error = np.abs(caster.cast(poses, angles) - want) / grid.resolution
        accuracy = {
            "within_one_cell": float(np.mean(error <= 1.0)),
            "max_error_cells": float(error.max()),
        }
        for density in ("exact", "table"):
            bound = sm.BeamModel(model, caster, density=density)
            bound.log_likelihood(scan, poses[:10])  # table built
            seconds = median_seconds(
                lambda b=bound: b.log_likelihood(scan, poses),
                repeats,
            )
            rate = poses_n * len(scan) / seconds / 1e6
            rows.append(
                {"caster": method, "density": density, "build_s": build, "m_per_s": rate} | accuracy
            )
            console.print(f"scoring {method} + {density}: {rate:.1f} M particle-beams/s")
    nav2_caster = sm.RayCaster(grid, "bresenham", max_range=r, unknown="occupied", off_map="hit")
    seconds = median_seconds(
        lambda: sm.BeamModel(model, nav2_caster).nav2_weights(scan, poses), repeats
    )
    beams = len(np.arange(0, len(scan), max((len(scan) - 1) // 59, 1)))
    rows.append(
        {
            "caster": "bresenham (nav2 mode)",
            "density": f"nav2 p += pz^3, {beams} beams",
            "build_s": 0.0,
            "m_per_s": poses_n * beams / seconds / 1e6,
            "within_one_cell": float("nan"),
            "max_error_cells": float("nan"),
        }
    )
    return rows


def report(em: list[dict], scoring: list[dict], poses_n: int, console: Console) -> None:
    t1 = Table(title="EM fit of the beam model (median s)")
    for c in ("data", "beams", "s", "iterations", "log-lik/beam"):
        t1.add_column(c)
    lines = [
        f"# Beam model benchmark ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/beam.py`; machine: {machine()}",
        "",
        TARGETS,
        "",
        "| data | beams | s | iterations | log-likelihood per beam |",
        "|---|---|---|---|---|",
    ]
    for r in em:
        cells = [
            r["data"],
            str(r["beams"]),
            f"{r['seconds']:.3f}",
            str(r["iterations"]),
            f"{r['log_likelihood_per_beam']:.6f}",
        ]
        t1.add_row(*cells)
        lines.append("| " + " | ".join(cells) + " |")
    t2 = Table(title=f"scoring {poses_n} poses x 360 beams, basement (M particle-beams/s)")
    heads = (
        "caster",
        "density",
        "build s",
        "M particle-beams/s",
        "within 1 cell",
        "max error (cells)",
    )
    for c in heads:
        t2.add_column(c)
    lines += ["", "| " + " | ".join(heads) + " |", "|---|---|---|---|---|---|"]
    for r in scoring:
        cells = [
            r["caster"],
            r["density"],
            f"{r['build_s']:.2f}",
            f"{r['m_per_s']:.1f}",
            "-" if np.isnan(r["within_one_cell"]) else f"{100 * r['within_one_cell']:.2f} %",
            "-" if np.isnan(r["max_error_cells"]) else f"{r['max_error_cells']:.2g}",
        ]
        t2.add_row(*cells)
        lines.append("| " + " | ".join(cells) + " |")
    console.print(t1)
    console.print(t2)
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "beam.json").write_text(
        json.dumps({"machine": machine(), "em": em, "scoring": scoring}, indent=1)
    )
    (out / "beam.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="1,000 poses, 3 runs")
    args = parser.parse_args()
    repeats, poses_n = (3, 1000) if args.quick else (7, 10_000)
    console = Console()
    em = em_rows(repeats, console)
    scoring = scoring_rows(repeats, poses_n, console)
    report(em, scoring, poses_n, console)


if __name__ == "__main__":
    main()
