"""Benchmark: the lut caster's build beside range_libc's giant LUT build, on the same maps and
semantics, at one thread and on the 2 cores.

Run from the repository root: ``python benchmarks/lut_build.py [--rounds N]``. Writes
``benchmarks/results/lut_build.json`` and ``lut_build.md``. For basement_hallways_5cm and
synthetic.map, each with unknown cells free and blocking: our lut at range_libc's 108 headings
and 500-cell range (``benchmarks/raycast.py``'s like-for-like settings), built N times in a
child process whose pool has one thread and in one with two (a pool's size is fixed at its
first use), CPU and wall seconds; range_libc's ``PyGiantLUTCast`` on the same blocked cells in
this process (one thread, it has no other), CPU seconds; medians over the rounds. The target of
the performance issue: no slower than the giant LUT's build, and <= 5 s on the 2 cores for
basement_hallways_5cm with unknown free and for synthetic.map.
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

sys.path.insert(0, str(Path(__file__).parent))
import peers
import sensormodels as sm
from _machine import in_pool, write_results
from raycast import MAX_RANGE_CELLS, PEER_BINS, ROOT, cpu_and_wall

MAPS = ["basement_hallways_5cm", "synthetic.map"]
POLICIES = ["free", "occupied"]


def grid_of(name: str) -> sm.OccupancyGrid:
    return sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / f"{name}.yaml")


def ours(name: str, unknown: str, rounds: int) -> dict[str, float]:
    """Medians of our lut's build, CPU and wall seconds, at this process's threads."""
    grid = grid_of(name)
    cpu, wall = [], []
    for _ in range(rounds):
        c, w = cpu_and_wall(
            lambda: sm.RayCaster(
                grid, "lut", max_range=MAX_RANGE_CELLS * grid.resolution,
                unknown=unknown, theta_bins=PEER_BINS,  # type: ignore[arg-type]
            )
        )  # fmt: skip
        cpu.append(c)
        wall.append(w)
    return {"cpu_s": statistics.median(cpu), "wall_s": statistics.median(wall)}


def child(threads: int, rounds: int) -> dict[str, dict[str, float]]:
    """:func:`ours` on every map and policy in a process with a pool of ``threads``."""
    args = ("--rounds", str(rounds), "--child")
    rows: dict[str, dict[str, float]] = in_pool(__file__, threads, *args)
    return rows


def peer(name: str, unknown: str, rounds: int) -> float | None:
    """Median CPU seconds of range_libc's giant LUT build on the same blocked cells."""
    rl = peers._range_libc()
    if rl is None:
        return None
    grid = grid_of(name)
    times = []
    for _ in range(rounds):
        omap = rl.PyOMap(peers.blocked_mask(grid, unknown))
        build = lambda omap=omap: rl.PyGiantLUTCast(omap, MAX_RANGE_CELLS, PEER_BINS)  # noqa: E731
        times.append(cpu_and_wall(build)[0])
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        rows = {f"{m} {u}": ours(m, u, args.rounds) for m in MAPS for u in POLICIES}
        print(json.dumps(rows))
        return
    load = tuple(round(v, 2) for v in os.getloadavg())
    one, two = child(1, args.rounds), child(2, args.rounds)
    record = []
    for m in MAPS:
        for u in POLICIES:
            key = f"{m} {u}"
            record.append({"map": m, "unknown": u, "one_thread": one[key], "two_threads": two[key],
                           "peer_cpu_s": peer(m, u, args.rounds)})  # fmt: skip
            print(record[-1], flush=True)
    lines = [
        f"# The lut build beside range_libc's giant LUT ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/lut_build.py --rounds {args.rounds}`: our lut at {PEER_BINS} "
        f"headings and {MAX_RANGE_CELLS} cells of range (raycast.py's like-for-like settings), "
        "range_libc's PyGiantLUTCast on the same blocked cells (unknown free: occupied cells "
        "only; blocking: occupied and unknown); medians of the rounds; load average before "
        f"{load}, after {tuple(round(v, 2) for v in os.getloadavg())}. Ours at one thread and "
        "on the 2 cores (child processes, a pool of one thread and of two); the peer has one "
        "thread. Target: no slower than the peer's build, and <= 5 s wall on the 2 cores for "
        "basement_hallways_5cm (unknown free) and synthetic.map."
        + (f" Skipped: {peers.SKIPPED}." if peers.SKIPPED else ""),
        "",
        "| map | unknown | ours CPU s, 1 thread | ours wall s, 1 thread | ours wall s, 2 threads "
        "| ours CPU s, 2 threads | peer CPU s | peer / ours (CPU, 1 thread) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in record:
        o, t, p = r["one_thread"], r["two_threads"], r["peer_cpu_s"]
        ratio = "-" if p is None else f"{p / o['cpu_s']:.2f}"
        lines.append(
            f"| {r['map']} | {r['unknown']} | {o['cpu_s']:.2f} | {o['wall_s']:.2f} | "
            f"{t['wall_s']:.2f} | {t['cpu_s']:.2f} | {'-' if p is None else f'{p:.2f}'} | "
            f"{ratio} |"
        )
    write_results("lut_build", {"rows": record, "load_before": load}, lines)


if __name__ == "__main__":
    main()
