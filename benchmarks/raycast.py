"""Benchmark: ray casting methods on real maps, with range_libc's query sets, beside the peers in
the same run.

Run from the repository root: ``python benchmarks/raycast.py [--quick]``. Writes
``benchmarks/results/raycast.json`` and ``raycast.md`` with the machine and the load. Two tables:

- **Like for like** (the peers of ``benchmarks/peers.py``: range_libc's casters and the plain C
  exact traversal, same queries, same process, interleaved rounds): under each of the two
  semantics, ``unknown="free"`` with rays from anywhere on the map (the peers' own work) and
  ``unknown="occupied"`` with rays from free cells (AMCL's work), per caster the CPU time of one
  thread (median of interleaved rounds; ``RAYON_NUM_THREADS=1``) for ours and the peer, the
  ratio (peer / ours: above 1 is faster than the peer; the median of the rounds' own ratios,
  with their quartiles), the share of rays within one cell of
  the exact traversal under the same policy for each, and ours at two threads (a child process
  with ``RAYON_NUM_THREADS=2``: the wall-time speedup over one thread). Headings of cddt, pcddt
  and lut: range_libc's 108 for both.
- **Ours on three maps**: build, memory and million rays/s on three query sets (below), with
  the policy each set is cast under.

Query sets (as range_libc's benchmarks): 1e6 uniform random (x, y, theta) over the whole map,
1e6 uniform over free cells, and the grid set (every 10th cell, 40 headings). Max range 500 cells.
Speeds are medians of repeated runs from Python (the machine is shared and noisy). Scale rows
build each method on range_libc's tiled maps (``../shared/data/maps``, skipped when absent).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

# One thread unless a child for the two-thread figures asks for more: rayon reads this once.
os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np
from rich.console import Console

sys.path.insert(0, str(Path(__file__).parent))
import peers
import sensormodels as sm
from _machine import machine
from _poses import free_poses, uniform_poses

ROOT = Path(__file__).resolve().parents[1]
MAPS = ["basement_hallways_5cm", "willow-full-0.05", "synthetic.map"]
SCALE_MAPS = ["huge_map", "gigantic_map"]
SHARED_MAPS = ROOT.parent / "shared" / "data" / "maps"
MAX_RANGE_CELLS = 500
TARGETS = (
    "the first ray-casting targets, set at two threads (basement, whole map): within-one-cell "
    "method >= 30 M/s, lut >= 60 M/s, "
    "lut build <= 2 s, distance transform <= 20 ms"
)


def query_sets(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    x0, y0, _ = grid.origin
    res = grid.resolution
    whole = uniform_poses(grid, n, rng)
    free_rays = free_poses(grid, n, rng)
    cols, rows = np.meshgrid(np.arange(0, grid.width, 10), np.arange(0, grid.height, 10))
    headings = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    cx = np.repeat(x0 + (cols.ravel() + 0.5) * res, 40)
    cy = np.repeat(y0 + (rows.ravel() + 0.5) * res, 40)
    grid_rays = np.column_stack([cx, cy, np.tile(headings, cols.size)])
    return {"whole": whole, "free": free_rays, "grid": grid_rays}


#: Headings of cddt, pcddt and lut in the like-for-like table: range_libc's.
PEER_BINS = 108
#: (unknown policy, query set) of the like-for-like table: the peers' work, then AMCL's.
SEMANTICS = (("free", "whole"), ("occupied", "free"))
LIKE_FOR_LIKE_MAP = "basement_hallways_5cm"


def cpu_and_wall(run: Callable[[], object]) -> tuple[float, float]:
    """CPU seconds (every thread of the process) and wall seconds of one call."""
    cpu, wall = time.process_time(), time.perf_counter()
    run()
    return time.process_time() - cpu, time.perf_counter() - wall


def ours(grid: sm.OccupancyGrid, method: str, unknown: str) -> sm.RayCaster:
    """Our caster as the like-for-like table builds it (range_libc's headings)."""
    bins = {"theta_bins": PEER_BINS} if method in sm.raycast.DEFAULT_THETA_BINS else {}
    max_range = MAX_RANGE_CELLS * grid.resolution
    return sm.RayCaster(grid, method, max_range=max_range, unknown=unknown, **bins)  # type: ignore[arg-type]


def peer(grid: sm.OccupancyGrid, method: str, unknown: str) -> Callable | None:
    """The peer of ``method``: the C traversal for exact, range_libc's caster for the others."""
    if method == "exact":
        return peers.c_exact(grid, unknown, MAX_RANGE_CELLS)
    return peers.range_libc_caster(grid, method, unknown, MAX_RANGE_CELLS, PEER_BINS)


def pair(grid: sm.OccupancyGrid, method: str, unknown: str, rays: np.ndarray, rounds: int) -> dict:
    """One like-for-like row: builds, interleaved rounds of both on ``rays``, accuracy."""
    built: list = []
    ours_build = cpu_and_wall(lambda: built.append(ours(grid, method, unknown)))[0]
    peer_build = cpu_and_wall(lambda: built.append(peer(grid, method, unknown)))[0]
    caster, other = built
    cells = peers.to_cells(grid, rays)
    cells = cells if method == "exact" else cells.astype(np.float32)
    times: dict[str, list[float]] = {"ours_cpu": [], "ours_wall": [], "peer_cpu": []}
    for _ in range(rounds):
        cpu, wall = cpu_and_wall(lambda: caster.cast_rays(rays))
        times["ours_cpu"].append(cpu)
        times["ours_wall"].append(wall)
        if other is not None:
            times["peer_cpu"].append(cpu_and_wall(lambda: other(cells))[0])
    truth = ours(grid, "exact", unknown).cast_rays(rays)

    def within(got: np.ndarray) -> float:
        return float(np.mean(np.abs(got - truth) <= grid.resolution))

    row = {"method": method, "unknown": unknown, "ours_build_cpu_s": ours_build}
    row |= {k: statistics.median(v) for k, v in times.items() if v}
    row["ours_within_one_cell"] = within(caster.cast_rays(rays))
    if other is not None:
        row["peer_build_cpu_s"] = peer_build
        row["peer_within_one_cell"] = within(np.asarray(other(cells), float) * grid.resolution)
        row |= peers.ratio_spread(times["peer_cpu"], times["ours_cpu"])
    return row


def like_for_like(n: int, rounds: int, console: Console) -> list[dict]:
    """Every caster against its peer under both semantics, one thread, on the basement map."""
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{LIKE_FOR_LIKE_MAP}.yaml")
    sets = query_sets(grid, n, np.random.default_rng(0))
    rows = []
    for unknown, set_name in SEMANTICS:
        for method in sm.raycast.METHODS:
            rows.append(pair(grid, method, unknown, sets[set_name], rounds) | {"rays": set_name})
            console.print(f"like for like, unknown {unknown}: {rows[-1]}")
    return rows


#: Heading bins of the bin-count table (cddt, pcddt, lut): speed against accuracy.
BIN_COUNTS = (54, 108, 180, 360)


def bin_rows(n: int, rounds: int, console: Console) -> list[dict]:
    """cddt, pcddt and lut at several bin counts, unknown free, whole-map rays, one thread:
    build and cast CPU seconds and the share within one cell of exact (the user's choice)."""
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{LIKE_FOR_LIKE_MAP}.yaml")
    rays = query_sets(grid, n, np.random.default_rng(0))["whole"]
    truth = ours(grid, "exact", "free").cast_rays(rays)
    rows = []
    for method in ("cddt", "pcddt", "lut"):
        for bins in BIN_COUNTS:
            start = time.process_time()
            caster = sm.RayCaster(
                grid, method, max_range=MAX_RANGE_CELLS * grid.resolution, unknown="free",
                theta_bins=bins,
            )  # fmt: skip
            build = time.process_time() - start
            cast = caster.cast_rays
            cpu = statistics.median(
                cpu_and_wall(lambda c=cast: c(rays))[0] for _ in range(rounds)
            )  # fmt: skip
            within = float(np.mean(np.abs(cast(rays) - truth) <= grid.resolution))
            rows.append({"method": method, "bins": bins, "build_cpu_s": build, "cpu_s": cpu})
            rows[-1] |= {"within_one_cell": within, "mb": caster.nbytes / 1e6}
            console.print(f"bins: {rows[-1]}")
    return rows


def bin_lines(rows: list[dict]) -> list[str]:
    """The bin-count table as markdown."""
    lines = ["| caster | bins | build CPU s | MB | cast CPU s | within 1 cell |"]
    lines.append("|---|---|---|---|---|---|")
    for r in rows:
        cells = [r["method"], str(r["bins"]), f"{r['build_cpu_s']:.2f}", f"{r['mb']:.0f}"]
        cells += [f"{r['cpu_s']:.3f}", f"{r['within_one_cell']:.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def serve(n: int) -> None:
    """A child of :func:`speedups`: for each line ``unknown method`` on stdin, the wall seconds
    of one cast of that row's query set at the process's RAYON_NUM_THREADS (rayon reads it
    once), as a line on stdout. Casters are built on first use."""
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{LIKE_FOR_LIKE_MAP}.yaml")
    sets = query_sets(grid, n, np.random.default_rng(0))
    policy_set = dict(SEMANTICS)
    casters: dict[tuple[str, str], sm.RayCaster] = {}
    for line in sys.stdin:
        unknown, method = line.split()
        if (unknown, method) not in casters:
            casters[unknown, method] = ours(grid, method, unknown)
        caster = casters[unknown, method]
        rays = sets[policy_set[unknown]]
        print(cpu_and_wall(lambda c=caster, r=rays: c.cast_rays(r))[1], flush=True)


def speedups(rows: list[dict], n: int, rounds: int) -> None:
    """Adds each row's wall time at one and at two threads and the speedup: two child processes
    alike but for RAYON_NUM_THREADS, so that neither inherits the other's caches, asked in turn
    (never at once) for one cast each a round; the speedup is the median of the rounds' own
    ratios, with its quartiles, as the like-for-like ratio is."""
    args = [sys.executable, __file__, "--serve", "--rays", str(n)]
    children = [
        subprocess.Popen(
            args,
            env=os.environ | {"RAYON_NUM_THREADS": str(threads)},
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        for threads in (1, 2)
    ]

    def ask(child: subprocess.Popen, row: dict) -> float:
        assert child.stdin is not None and child.stdout is not None
        child.stdin.write(f"{row['unknown']} {row['method']}\n")
        child.stdin.flush()
        return float(child.stdout.readline())

    for row in rows:
        for child in children:
            ask(child, row)  # built, and warm
        one, two = zip(*[[ask(c, row) for c in children] for _ in range(rounds)], strict=True)
        row["ours_wall_1_thread"], row["ours_wall_2_threads"] = map(statistics.median, (one, two))
        spread = peers.ratio_spread(list(one), list(two))
        row["speedup_2_threads"] = spread["ratio"]
        row["speedup_q25"], row["speedup_q75"] = spread["ratio_q25"], spread["ratio_q75"]
    for child in children:
        assert child.stdin is not None
        child.stdin.close()
        child.wait()


def rate(caster: sm.RayCaster, rays: np.ndarray, repeats: int) -> float:
    """Million rays a second, median wall time of ``repeats`` casts."""
    caster.cast_rays(rays[:1000])
    times = [cpu_and_wall(lambda: caster.cast_rays(rays))[1] for _ in range(repeats)]
    return len(rays) / statistics.median(times) / 1e6


def build(grid: sm.OccupancyGrid, method: str, **kw: object) -> tuple[sm.RayCaster | str, float]:
    """A caster and its build's wall seconds, or the refusal's message."""
    start = time.perf_counter()
    try:
        caster = sm.RayCaster(grid, method, max_range=MAX_RANGE_CELLS * grid.resolution, **kw)  # type: ignore[arg-type]
    except sm.InvalidArgumentError as exc:
        return f"refused: {exc}", time.perf_counter() - start
    return caster, time.perf_counter() - start


#: The policy each query set of the table of ours is cast under: the whole map and the grid set
#: as the peers cast them (unknown free), the free-cell set as AMCL does (unknown blocks).
SET_POLICY = {"whole": "free", "free": "occupied", "grid": "free"}


def ours_rows(name: str, n: int, repeats: int, console: Console) -> list[dict]:
    """Build, memory, speeds on the three query sets and accuracy of every caster on one map."""
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{name}.yaml")
    sets = query_sets(grid, n, np.random.default_rng(MAPS.index(name)))
    dt = [cpu_and_wall(lambda: sm.distance_transform(grid))[1] for _ in range(11)]
    rows = [
        {
            "method": "distance transform",
            "map": name,
            "build_s": statistics.median(dt),
            "memory_mb": grid.width * grid.height * 4 / 1e6,
        }
    ]
    reference = None
    for method in sm.raycast.METHODS:
        casters, seconds = {}, {}
        for policy in ("free", "occupied"):
            casters[policy], seconds[policy] = build(grid, method, unknown=policy)
            assert isinstance(casters[policy], sm.RayCaster), casters[policy]
        speeds = {k: rate(casters[SET_POLICY[k]], rays, repeats) for k, rays in sets.items()}
        ranges = casters["occupied"].cast_rays(sets["free"])
        if method == "exact":
            reference = ranges
        err = np.abs(ranges - reference) / grid.resolution
        rows.append(
            {
                "method": method,
                "map": name,
                "build_s": seconds["free"],
                "memory_mb": casters["free"].nbytes / 1e6,
                **{f"{k}_mrays_s": v for k, v in speeds.items()},
                "mean_err_cells": float(err.mean()),
                "max_err_cells": float(err.max()),
                "within_one_cell": float(np.mean(err <= 1.0)),
            }
        )
        console.print(f"{name} {method}: build {seconds['free']:.2f} s, {speeds}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "--quick", action="store_true", help="1e5 rays a set, 3 runs, no scale rows"
    )
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--rays", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    n, repeats = (100_000, 3) if args.quick else (1_000_000, 9)
    if args.serve:
        serve(args.rays)
        return
    console = Console()
    load_before = os.getloadavg()
    peer_rows = like_for_like(n, repeats, console)
    speedups(peer_rows, n, repeats)
    bins = bin_rows(n, repeats, console)
    rows = [row for name in MAPS for row in ours_rows(name, n, repeats, console)]
    if not args.quick:
        for name in SCALE_MAPS:
            path = SHARED_MAPS / f"{name}.png"
            if not path.exists():
                console.print(f"{path} absent: scale row skipped")
                continue
            yaml_path = Path("/tmp") / f"sensormodels-bench-{name}.yaml"
            yaml_path.write_text(
                f"image: {path}\nresolution: 0.05\norigin: [0, 0, 0]\n"
                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
            )
            grid = sm.OccupancyGrid.from_yaml(yaml_path)
            label = f"{name} ({grid.width}x{grid.height})"
            for method in sm.raycast.METHODS:
                if method == "lut":
                    need = sm.lut_memory(grid, theta_bins=120) / 1e6
                    console.print(f"{label} lut would need {need:.0f} MB")
                caster, seconds = build(grid, method)
                rows.append(
                    {
                        "method": method,
                        "map": label,
                        "build_s": seconds,
                        "memory_mb": caster.nbytes / 1e6
                        if isinstance(caster, sm.RayCaster)
                        else None,
                        "note": caster if isinstance(caster, str) else "",
                    }
                )
                del caster
    report(rows, peer_rows, bins, console, n, load_before)


def _fmt(v: object, spec: str) -> str:
    return "" if v is None else format(v, spec)


#: The like-for-like targets of the performance issue (CPU-time ratio at one thread).
RATIO_TARGETS = {"exact": 3.0, "marching": 3.0, "cddt": 2.0, "pcddt": 2.0, "lut": 3.0}


def peer_lines(rows: list[dict]) -> list[str]:
    """The like-for-like table as markdown."""
    head = (
        "| unknown, rays | caster | peer | ours CPU s | peer CPU s | ratio [quartiles] (target) "
        "| ours within 1 cell | peer within 1 cell | 2 threads: speedup [quartiles] "
        "| ours build CPU s | peer build CPU s |"
    )
    lines = [head, "|" + "---|" * 11]
    names = {"exact": "C exact traversal"} | {
        k: f"range_libc {v[2:]}" + (" pruned" if k == "pcddt" else "")
        for k, v in peers.RANGE_LIBC.items()
    }
    for r in rows:
        target = RATIO_TARGETS.get(r["method"])
        ratio = _fmt(r.get("ratio"), ".2f")
        if "ratio_q25" in r:
            ratio += f" [{r['ratio_q25']:.2f}-{r['ratio_q75']:.2f}]"
        ratio += f" (>= {target:g})" if target else ""
        cells = [
            f"{r['unknown']}, {r['rays']}",
            r["method"],
            names[r["method"]] if "ratio" in r else "skipped",
            _fmt(r["ours_cpu"], ".3f"),
            _fmt(r.get("peer_cpu"), ".3f"),
            ratio,
            _fmt(r["ours_within_one_cell"], ".3f"),
            _fmt(r.get("peer_within_one_cell"), ".3f"),
            _fmt(r.get("speedup_2_threads"), ".2f")
            + (f" [{r['speedup_q25']:.2f}-{r['speedup_q75']:.2f}]" if "speedup_q25" in r else ""),
            _fmt(r["ours_build_cpu_s"], ".2f"),
            _fmt(r.get("peer_build_cpu_s"), ".2f"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def ours_lines(rows: list[dict]) -> list[str]:
    """The table of ours on three maps as markdown."""
    columns = ["method", "map", "build s", "MB", "whole", "free", "grid"]
    columns += ["mean err", "max err", "<= 1 cell"]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        cells = [
            r["method"],
            r["map"],
            _fmt(r.get("build_s"), ".3f"),
            _fmt(r.get("memory_mb"), ".1f"),
            _fmt(r.get("whole_mrays_s"), ".1f"),
            _fmt(r.get("free_mrays_s"), ".1f"),
            _fmt(r.get("grid_mrays_s"), ".1f"),
            _fmt(r.get("mean_err_cells"), ".3f"),
            _fmt(r.get("max_err_cells"), ".1f"),
            _fmt(r.get("within_one_cell"), ".3f"),
        ]
        if r.get("note"):
            cells[-1] = r["note"][:60]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def report(
    rows: list[dict], peer_rows: list[dict], bins: list[dict], console: Console, n: int, load: tuple
) -> None:
    info = machine()
    load_after = os.getloadavg()
    skipped = "; ".join(f"{k}: {v}" for k, v in peers.SKIPPED.items()) or "none"
    text = [
        f"# Ray casting benchmark ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/raycast.py`; machine: {info}; load average (1, 5, 15 min) before "
        f"{tuple(round(v, 2) for v in load)}, after {tuple(round(v, 2) for v in load_after)}. "
        f"Max range {MAX_RANGE_CELLS} cells, {n:.0e} rays a set. Peers skipped: {skipped}.",
        "",
        f"## Like for like: {LIKE_FOR_LIKE_MAP}, the peers in the same run",
        "",
        "CPU seconds of one thread for the whole set (median of interleaved rounds); ratio = "
        "peer / ours (above 1: ours is faster), the median over the rounds of each round's "
        "ratio, with its quartiles (the spread the shared machine leaves); within 1 cell: "
        "share of rays within one cell of the exact traversal under the same policy; two "
        "threads: our wall time at one thread over two (two child processes alike but for "
        "RAYON_NUM_THREADS, asked in turn; the median of the rounds' ratios). Semantics: "
        "unknown free with rays uniform over the whole map (the peers' work), unknown "
        "blocking with rays from free cells (AMCL's). cddt, pcddt, lut "
        f"at {PEER_BINS} headings for both. range_libc's casts take float32 cell coordinates, "
        "the C traversal and ours float64 (ours: world coordinates, converted inside).",
        "",
        *peer_lines(peer_rows),
        "",
        "## Heading bins: the user's choice of speed against accuracy",
        "",
        f"{LIKE_FOR_LIKE_MAP}, unknown free, rays uniform over the whole map, one thread.",
        "",
        *bin_lines(bins),
        "",
        "## Ours on three maps",
        "",
        "M rays/s (median, one thread): whole and grid sets cast with unknown free, the "
        "free-cell set with unknown blocking; build s and MB of the unknown-free build; errors "
        "against exact on the free-cell set, in cells. Scale rows: builds with unknown "
        f"blocking. {TARGETS}.",
        "",
        *ours_lines(rows),
    ]
    console.print("\n".join(text))
    out = ROOT / "benchmarks" / "results"
    result = {
        "machine": info,
        "date": time.strftime("%Y-%m-%d"),
        "rays_per_set": n,
        "load_before": load,
        "load_after": load_after,
        "skipped_peers": peers.SKIPPED,
        "like_for_like": peer_rows,
        "heading_bins": bins,
        "rows": rows,
    }
    (out / "raycast.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "raycast.md").write_text("\n".join(text) + "\n")


if __name__ == "__main__":
    main()
