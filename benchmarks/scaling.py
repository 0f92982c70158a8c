"""Benchmark: how each ray caster's cost grows with the map, the beams of a scan and the
particles of a filter.

Run from the repository root: ``python benchmarks/scaling.py [--quick]``. Writes
``benchmarks/results/scaling.json``, ``scaling.md`` and the plot ``scaling.png``, with the
machine and the load. One thread (``RAYON_NUM_THREADS=1``), CPU time, medians of repeated runs.
AMCL's work throughout: unknown cells block, poses from free cells, 360 bearings over the full
circle unless the beams vary, max range 500 cells; cddt / pcddt at 180 headings, lut at 120
(the defaults).

- Map size: basement_hallways_5cm (1200 x 1200 cells) and range_libc's tiled huge_map and
  gigantic_map (``../shared/data/maps``, skipped when absent): build CPU seconds, memory, and CPU
  seconds of 1e5 rays. A method whose memory would pass the budget is refused and shown so.
- Beams: 1,000 poses with 60 to 1,440 beams each, on basement.
- Particles: 100 to 100,000 poses of 360 beams, on basement.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, median_seconds
from _poses import free_poses

ROOT = Path(__file__).resolve().parents[1]
SHARED_MAPS = ROOT.parent / "shared" / "data" / "maps"
MAX_RANGE_CELLS = 500
#: Bytes a caster may take here: the tiled maps' tables are gigabytes (the machine has 24 GB).
MEMORY = 6 * 2**30
CPU = time.process_time


def caster(grid: sm.OccupancyGrid, method: str) -> sm.RayCaster | str:
    """The caster, or the reason it was refused."""
    try:
        return sm.RayCaster(
            grid, method, max_range=MAX_RANGE_CELLS * grid.resolution, memory_limit=MEMORY
        )  # type: ignore[arg-type]
    except sm.InvalidArgumentError as exc:
        return f"refused: {exc}"


def maps(quick: bool) -> list[tuple[str, sm.OccupancyGrid]]:
    """basement and, unless quick and where the shared data is present, the tiled maps."""
    out = [
        (
            "basement_hallways_5cm",
            sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "basement_hallways_5cm.yaml"),
        )
    ]
    for name in () if quick else ("huge_map", "gigantic_map"):
        path = SHARED_MAPS / f"{name}.png"
        if path.exists():
            yaml_path = Path("/tmp") / f"sensormodels-scaling-{name}.yaml"
            yaml_path.write_text(
                f"image: {path}\nresolution: 0.05\norigin: [0, 0, 0]\n"
                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
            )
            out.append((name, sm.OccupancyGrid.from_yaml(yaml_path, max_pixels=2 * 10**8)))
    return out


def map_rows(repeats: int, n: int, quick: bool) -> list[dict]:
    rows = []
    for name, grid in maps(quick):
        rays = free_poses(grid, n, np.random.default_rng(0))
        for method in sm.raycast.METHODS:
            start = time.process_time()
            built = caster(grid, method)
            build = time.process_time() - start
            row = {"map": name, "cells": grid.width * grid.height, "method": method}
            if isinstance(built, str):
                rows.append(row | {"note": built})
            else:
                seconds = median_seconds(lambda c=built, r=rays: c.cast_rays(r), repeats, CPU)
                rows.append(row | {"build_cpu_s": build, "mb": built.nbytes / 1e6})
                rows[-1]["cpu_s_per_1e5_rays"] = seconds * 1e5 / n
            print(rows[-1], flush=True)
            del built
    return rows


def scan_rows(repeats: int, quick: bool) -> list[dict]:
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "basement_hallways_5cm.yaml")
    casters = {m: caster(grid, m) for m in sm.raycast.METHODS}
    rows = []
    beams = (60, 180, 360, 720) if quick else (60, 180, 360, 720, 1440)
    particles = (100, 1000, 10_000) if quick else (100, 1000, 10_000, 100_000)
    cases = [("beams", k, 1000) for k in beams] + [("particles", 360, n) for n in particles]
    for kind, k, n in cases:
        poses = free_poses(grid, n, np.random.default_rng(1))
        angles = np.linspace(-np.pi, np.pi, k, endpoint=False)
        for method, c in casters.items():
            assert isinstance(c, sm.RayCaster), c
            seconds = median_seconds(lambda c=c, p=poses, a=angles: c.cast(p, a), repeats, CPU)
            rows.append({"vary": kind, "beams": k, "poses": n, "method": method})
            rows[-1]["cpu_ns_per_ray"] = seconds / (k * n) * 1e9
            print(rows[-1], flush=True)
    return rows


def plot(maps_: list[dict], scans: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for method in sm.raycast.METHODS:
        ok = [r for r in maps_ if r["method"] == method and "note" not in r]
        axes[0].plot([r["cells"] for r in ok], [r["cpu_s_per_1e5_rays"] for r in ok], "o-")
        for ax, kind, key in ((axes[1], "beams", "beams"), (axes[2], "particles", "poses")):
            rows = [r for r in scans if r["method"] == method and r["vary"] == kind]
            ax.plot([r[key] for r in rows], [r["cpu_ns_per_ray"] for r in rows], "o-", label=method)
    axes[0].set(xlabel="map cells", ylabel="CPU s per 1e5 rays", title="map size")
    axes[1].set(xlabel="beams a scan (1,000 poses)", ylabel="CPU ns per ray", title="beams")
    axes[2].set(xlabel="poses (360 beams)", ylabel="CPU ns per ray", title="particles")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[2].legend()
    fig.suptitle("ray casting cost, one thread, unknown cells blocking, rays from free cells")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def report(maps_: list[dict], scans: list[dict], load: tuple) -> None:
    out = ROOT / "benchmarks" / "results"
    plot(maps_, scans, out / "scaling.png")
    lines = [
        f"# Ray-casting cost against map size, beams and particles ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/scaling.py`; machine: {machine()}; load average before {load}, "
        f"after {tuple(round(v, 2) for v in os.getloadavg())}. One thread, CPU time, unknown "
        "cells blocking, rays from free cells. Plot: `scaling.png`.",
        "",
        "| map | cells | method | build CPU s | MB | CPU s per 1e5 rays |",
        "|---|---|---|---|---|---|",
    ]
    for r in maps_:
        cells = [r["map"], f"{r['cells']:,}", r["method"]]
        if "note" in r:
            cells += [r["note"][:80], "", ""]
        else:
            cells += [f"{r['build_cpu_s']:.2f}", f"{r['mb']:.0f}", f"{r['cpu_s_per_1e5_rays']:.4f}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "| varied | beams | poses | " + " | ".join(sm.raycast.METHODS) + " |"]
    lines += ["|---|---|---|" + "---|" * len(sm.raycast.METHODS)]
    keys = sorted(
        {(r["vary"], r["beams"], r["poses"]) for r in scans}, key=lambda k: (k[0], k[1] * k[2])
    )
    for key in keys:
        got = {
            r["method"]: r["cpu_ns_per_ray"]
            for r in scans
            if (r["vary"], r["beams"], r["poses"]) == key
        }
        lines.append(
            f"| {key[0]} | {key[1]} | {key[2]:,} | "
            + " | ".join(f"{got[m]:.1f} ns" for m in sm.raycast.METHODS)
            + " |"
        )
    (out / "scaling.md").write_text("\n".join(lines) + "\n")
    result = {"machine": machine(), "load_before": load, "maps": maps_, "scans": scans}
    (out / "scaling.json").write_text(json.dumps(result, indent=1) + "\n")
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="basement only, fewer sizes")
    args = parser.parse_args()
    load = tuple(round(v, 2) for v in os.getloadavg())
    repeats = 3
    maps_ = map_rows(repeats, 10_000 if args.quick else 100_000, args.quick)
    report(maps_, scan_rows(repeats, args.quick), load)


if __name__ == "__main__":
    main()
