"""Benchmark: scoring a sonar ring from a particle cloud, the cone table against the exact cone,
and the ring simulator.

Run from the repository root: ``python benchmarks/sonar.py [--quick]``. Prints a table and writes
``benchmarks/results/sonar.json`` and ``.md`` with the machine.

- Scoring 10,000 poses x a 24-transducer ring (15 deg, 10 m) with the sonar beam model on the
  Willow Garage map (5 cm, 1165 x 945): a cloud of 0.3 m / 0.2 rad (std) about a free pose, and
  a cloud uniform over the free cells; z* from the exact cone and from the cone table (120 and
  360 headings), the density exact or tabulated. No peer library models a sonar cone; the
  like-for-like reference is the same ring scored with one exact ray per transducer (the
  cone's axis, ``RayCaster("marching")``), the "beam model on sonar" that the lecture warns of.
- The cone table's error against the exact cone over 20,000 random free transducer poses.
- Ring simulation: 2,000 full rings from random free poses, each schedule, plain and specular.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, median_seconds

ROOT = Path(__file__).resolve().parents[1]
TARGETS = "targets: scoring >= 50 M particle-transducers/s; ring simulation >= 1,000 rings/s"
RING = sm.SonarRing.uniform(24, radius=0.2, max_range=10.0)
MIXTURE = sm.BeamParams(0.85, 0.07, 0.02, 0.06, 0.03, 0.5, 10.0)


def cpu_seconds(run) -> tuple[float, float]:
    """Wall and CPU (user + system, all threads) seconds of one call."""
    t0, c0 = time.perf_counter(), os.times()
    run()
    c1 = os.times()
    return time.perf_counter() - t0, (c1.user - c0.user) + (c1.system - c0.system)


def free_poses(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    free = np.argwhere((grid.state == sm.CellState.FREE) & (sm.distance_transform(grid) > 0.3))
    pick = free[rng.integers(0, len(free), n)]
    xy = np.array(grid.origin[:2]) + (pick[:, ::-1] + rng.uniform(0, 1, (n, 2))) * grid.resolution
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])


def scoring(grid, n, repeats, rows, rng) -> dict[str, float]:
    centre = free_poses(grid, 1, rng)[0]
    clouds = {
        "0.3 m cloud": centre + rng.normal(0, 1, (n, 3)) * [0.3, 0.3, 0.2],
        "uniform over free cells": free_poses(grid, n, rng),
    }
    exact_cone = sm.SonarCone(grid, RING.opening, RING.max_range)
    scan = sm.SonarScan(exact_cone.cast(centre[None], RING.mounts)[0], RING)
    params = sm.SonarBeamParams(MIXTURE, RING.opening)
    builds = {}
    models = {"exact cone": sm.SonarBeamModel(params, exact_cone)}
    for bins in (120, 360):
        wall, cpu = cpu_seconds(
            lambda b=bins: builds.setdefault(b, params.cone(grid, theta_bins=b))
        )
        rows.append(
            {"case": f"cone table build, {bins} headings", "ms": wall * 1e3, "cpu_ms": cpu * 1e3}
        )
        models[f"cone table {bins}"] = sm.SonarBeamModel(params, builds[bins])
        models[f"cone table {bins}, density table"] = sm.SonarBeamModel(
            params, builds[bins], density="table"
        )
    axis = sm.BeamModel(MIXTURE, sm.RayCaster(grid, "marching", max_range=RING.max_range))
    laser = sm.LaserScan.from_angles(scan.ranges, RING.mounts[:, 2], range_min=0.0, range_max=10.0)
    for cloud, poses in clouds.items():
        for label, model in models.items():
            fewer = poses[: max(1, n // 20)] if label == "exact cone" else poses
            model.log_likelihood(scan, fewer[:10])
            seconds = median_seconds(lambda m=model, p=fewer: m.log_likelihood(scan, p), repeats)
            _, cpu = cpu_seconds(lambda m=model, p=fewer: m.log_likelihood(scan, p))
            rate = len(fewer) * len(RING) / seconds
            rows.append(
                {
                    "case": f"scoring {len(fewer)} poses x 24, {cloud}, {label}",
                    "ms": seconds * 1e3,
                    "cpu_ms": cpu * 1e3,
                    "M_particle_transducers_per_s": rate / 1e6,
                }
            )
        # The axis ray only (no cone), on the same work: mounts differ per transducer, so one
        # ray each from the pose composed with its mount, as a laser whose beams share the
        # ring's centre (the ring radius moved to the centre: the same number of casts).
        seconds = median_seconds(lambda p=poses: axis.log_likelihood(laser, p), repeats)
        rows.append(
            {
                "case": f"scoring {n} poses x 24, {cloud}, axis ray only (marching beam model)",
                "ms": seconds * 1e3,
                "M_particle_transducers_per_s": n * 24 / seconds / 1e6,
            }
        )
    return {b: c for b, c in builds.items()}


def table_error(grid, builds, rng) -> list[dict[str, float]]:
    rays = free_poses(grid, 20_000, rng)
    exact = sm.SonarCone(grid, RING.opening, RING.max_range).cast(rays, [[0.0, 0.0, 0.0]])[:, 0]
    out = []
    for bins, cone in builds.items():
        err = np.abs(cone.cast(rays, [[0.0, 0.0, 0.0]])[:, 0] - exact)
        out.append(
            {
                "headings": bins,
                "median_m": float(np.median(err)),
                "p95_m": float(np.percentile(err, 95)),
                "within_5cm": float(np.mean(err <= 0.05)),
                "max_m": float(err.max()),
            }
        )
    return out


def simulation(grid, repeats, rows, rng) -> None:
    poses = free_poses(grid, 2000, rng)
    for label, critical in (
        ("every surface echoes", None),
        ("specular 30 deg, bounce", np.radians(30)),
    ):
        sim = sm.RingSimulator(grid, RING, MIXTURE, critical_angle=critical, beyond="bounce")
        for schedule in ("sequential", "groups:6", "groups:24"):
            seconds = median_seconds(lambda s=sim, k=schedule: s.simulate(poses, k, rng=1), repeats)
            crosstalk = sim.simulate(poses, schedule, rng=1).crosstalk_fraction
            rows.append(
                {
                    "case": f"simulate 2000 rings of 24, {label}, {schedule}",
                    "ms": seconds * 1e3,
                    "rings_per_s": len(poses) / seconds,
                    "crosstalk": crosstalk,
                    "scan_time_s": sim.scan_time(schedule),
                }
            )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="1,000 poses, 3 runs")
    args = parser.parse_args()
    repeats, n = (3, 1000) if args.quick else (7, 10_000)
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "willow-full-0.05.yaml")
    rng = np.random.default_rng(0)
    rows: list[dict] = []
    load = os.getloadavg()
    builds = scoring(grid, n, repeats, rows, rng)
    errors = table_error(grid, builds, rng)
    simulation(grid, repeats, rows, rng)
    result = {
        "machine": machine(),
        "load_before": load,
        "load_after": os.getloadavg(),
        "threads": os.environ.get("RAYON_NUM_THREADS", "all cores"),
        "targets": TARGETS,
        "rows": rows,
        "table_error": errors,
    }
    out = ROOT / "benchmarks" / "results"
    out.mkdir(exist_ok=True)
    (out / "sonar.json").write_text(json.dumps(result, indent=1))
    (out / "sonar.md").write_text(markdown(result))
    table = Table(title=TARGETS)
    for key in ("case", "ms", "cpu_ms", "M_particle_transducers_per_s", "rings_per_s"):
        table.add_column(key)
    for r in rows:
        table.add_row(
            *(
                fmt(r.get(k))
                for k in ("case", "ms", "cpu_ms", "M_particle_transducers_per_s", "rings_per_s")
            )
        )
    Console().print(table)
    Console().print(errors)


def fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def markdown(result: dict) -> str:
    lines = [
        "# Sonar benchmark",
        "",
        f"`python benchmarks/sonar.py` on {result['machine']}; load average before "
        f"{result['load_before'][0]:.2f}, after {result['load_after'][0]:.2f}; rayon threads: "
        f"{result['threads']}. {result['targets']}. Medians of repeated runs; CPU time is all "
        "threads' user + system time of one run.",
        "",
        "| case | ms | CPU ms | M particle-transducers/s | rings/s | crosstalk | s a scan |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        keys = (
            "ms",
            "cpu_ms",
            "M_particle_transducers_per_s",
            "rings_per_s",
            "crosstalk",
            "scan_time_s",
        )
        lines.append(f"| {r['case']} | " + " | ".join(fmt(r.get(k)) for k in keys) + " |")
    lines += [
        "",
        "The cone table against the exact cone, 20,000 random free transducer poses (metres):",
        "",
        "| headings | median | 95th percentile | within 5 cm | max |",
        "|---|---|---|---|---|",
    ]
    for e in result["table_error"]:
        lines.append(
            f"| {e['headings']} | {e['median_m']:.4f} | {e['p95_m']:.3f} | {e['within_5cm']:.1%} "
            f"| {e['max_m']:.2f} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
