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

- **Like for like** with range_libc (``benchmarks/peers.py``), one thread, CPU time: the same
  scenario with unknown cells free (range_libc has no unknown policy; the scoring table above
  keeps nav2's unknown-blocks policy), cddt / pcddt / lut at range_libc's 108 headings. range_libc's
  fused call is compiled out of its package (see ``peers.py``), so its figure is
  ``calc_range_many`` on the 3.6 M (pose, beam) rays alone, without the sensor model: a lower
  bound of its fused cost. Ours is the fused ``BeamModel.log_likelihood`` with the table
  density (cast and score).

Speeds are medians of repeated runs (the machine is shared and noisy).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

# One thread: the like-for-like ratios are per thread (rayon reads this once, at first use).
os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import peers
import sensormodels as sm
from _machine import machine, median_seconds
from _poses import uniform_poses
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
    model = scenario_model(r)
    rng = np.random.default_rng(1)
    x0, y0, _ = grid.origin
    poses = uniform_poses(grid, poses_n, rng)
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


def scenario(grid: sm.OccupancyGrid, poses_n: int) -> tuple[np.ndarray, np.ndarray, sm.LaserScan]:
    """range_libc's particle scenario: poses uniform over the map, 360 bearings, a scan
    simulated at a free pose with the model's noise (unknown cells free)."""
    rng = np.random.default_rng(1)
    x0, y0, _ = grid.origin
    poses = uniform_poses(grid, poses_n, rng)
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    r = 500 * grid.resolution
    exact = sm.RayCaster(grid, "exact", max_range=r, unknown="free")
    free = np.argwhere(grid.state == sm.CellState.FREE)[12345]
    at = [[x0 + (free[1] + 0.5) * grid.resolution, y0 + (free[0] + 0.5) * grid.resolution, 0.3]]
    ranges = scenario_model(r).sample(exact.cast(at, angles)[0], rng)
    return poses, angles, sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=r)


def scenario_model(r: float) -> sm.BeamParams:
    """The scenario's beam model at max range r."""
    return sm.BeamParams(0.8, 0.1, 0.05, 0.05, sigma_hit=0.1, lambda_short=0.5, max_range=r)


def peer_rows(repeats: int, poses_n: int, console: Console) -> list[dict]:
    """Fused scoring of ours against range_libc's casts of the same rays, one thread, CPU."""
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "basement_hallways_5cm.yaml")
    poses, angles, scan = scenario(grid, poses_n)
    r = 500 * grid.resolution
    rays = np.column_stack(
        [np.repeat(poses[:, :2], len(angles), axis=0), (poses[:, 2:] + angles).ravel()]
    )
    cells = peers.to_cells(grid, rays).astype(np.float32)
    want = sm.RayCaster(grid, "exact", max_range=r, unknown="free").cast(poses, angles).ravel()
    rows = []
    for method in ("marching", "cddt", "pcddt", "lut"):
        bins = {"theta_bins": 108} if method != "marching" else {}
        caster = sm.RayCaster(grid, method, max_range=r, unknown="free", **bins)  # type: ignore[arg-type]
        bound = sm.BeamModel(scenario_model(r), caster, density="table")
        bound.log_likelihood(scan, poses[:10])  # table built
        peer = peers.range_libc_caster(grid, method, "free", 500, 108)
        ours_cpu, peer_cpu = [], []
        for _ in range(repeats):
            start = time.process_time()
            bound.log_likelihood(scan, poses)
            ours_cpu.append(time.process_time() - start)
            if peer is not None:
                start = time.process_time()
                peer(cells)
                peer_cpu.append(time.process_time() - start)

        def within(got: np.ndarray) -> float:
            return float(np.mean(np.abs(np.asarray(got, float).ravel() - want) <= grid.resolution))

        row = {"caster": method, "ours_cpu_s": statistics.median(ours_cpu)}
        row["ours_within_one_cell"] = within(caster.cast(poses, angles))
        if peer is not None:
            row["peer_cpu_s"] = statistics.median(peer_cpu)
            row["peer_within_one_cell"] = within(peer(cells) * grid.resolution)
            row |= peers.ratio_spread(peer_cpu, ours_cpu)
        rows.append(row)
        console.print(f"like for like {row}")
    return rows


def peer_lines(rows: list[dict], poses_n: int) -> list[str]:
    """The like-for-like table as markdown."""
    skipped = "; ".join(f"{k}: {v}" for k, v in peers.SKIPPED.items()) or "none"
    lines = [
        "",
        f"## Like for like: {poses_n} poses x 360 beams, unknown free, one thread (CPU s)",
        "",
        "Ours: fused cast and table density (`BeamModel.log_likelihood`); range_libc: "
        "`calc_range_many` of the same rays alone (its fused call is compiled out of the "
        "package: a lower bound of its cost). Ratio = range_libc / ours (target >= 2), the "
        "median over interleaved rounds of each round's ratio, with its quartiles. Within "
        f"1 cell: expected ranges against the exact traversal. Peers skipped: {skipped}.",
        "",
        "| caster | ours CPU s | range_libc CPU s | ratio [quartiles] | ours within 1 cell | "
        "range_libc within 1 cell |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [r["caster"], f"{r['ours_cpu_s']:.3f}", f"{r.get('peer_cpu_s', float('nan')):.3f}"]
        ratio = f"{r.get('ratio', float('nan')):.2f}"
        ratio += f" [{r['ratio_q25']:.2f}-{r['ratio_q75']:.2f}]" if "ratio_q25" in r else ""
        cells += [ratio, f"{r['ours_within_one_cell']:.3f}"]
        cells += [f"{r.get('peer_within_one_cell', float('nan')):.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def report(
    em: list[dict], scoring: list[dict], like: list[dict], poses_n: int, console: Console
) -> None:
    t1 = Table(title="EM fit of the beam model (median s)")
    for c in ("data", "beams", "s", "iterations", "log-lik/beam"):
        t1.add_column(c)
    lines = [
        f"# Beam model benchmark ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/beam.py`; machine: {machine()}; one thread (RAYON_NUM_THREADS=1); "
        f"load average (1, 5, 15 min) after the run {tuple(round(v, 2) for v in os.getloadavg())}",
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
    lines += peer_lines(like, poses_n)
    console.print(t1)
    console.print(t2)
    console.print("\n".join(peer_lines(like, poses_n)))
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    result = {"machine": machine(), "load_after": os.getloadavg(), "em": em, "scoring": scoring}
    (out / "beam.json").write_text(json.dumps(result | {"like_for_like": like}, indent=1))
    (out / "beam.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="1,000 poses, 3 runs")
    args = parser.parse_args()
    repeats, poses_n = (3, 1000) if args.quick else (7, 10_000)
    console = Console()
    em = em_rows(repeats, console)
    scoring = scoring_rows(repeats, poses_n, console)
    # More rounds for the ratios: on the shared machine a method's seven rounds could all
    # fall in one busy spell (lut's ratio read 1.59 and 2.55 in two runs minutes apart).
    like = peer_rows(3 * repeats, poses_n, console)
    report(em, scoring, like, poses_n, console)


if __name__ == "__main__":
    main()
