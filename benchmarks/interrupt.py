"""Ctrl-C in long calls into the Rust core: how soon after SIGINT the call raises
KeyboardInterrupt (the target is 0.5 s), and what the watching costs a call that is not
interrupted (the hand-off to a pool thread, taken from 100,000 items of work up).

Run from the repository root: ``python benchmarks/interrupt.py [--trials 10]``. Writes
``benchmarks/results/interrupt.{md,json}``.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sensormodels as sm
from _machine import write_results
from sensormodels.models.beam import fit_beam_em


def room(cells: int = 2000) -> sm.OccupancyGrid:
    """An empty square of ``cells`` a side at 5 cm: rays of up to 2 * cells cells."""
    return sm.OccupancyGrid(np.zeros((cells, cells), dtype=np.int8), 0.05)


def rays(n: int) -> np.ndarray:
    """``n`` rays (x, y, theta) over the first 100 m square, the same every time."""
    rng = np.random.default_rng(0)
    return np.column_stack(
        [rng.uniform(0, 100, n), rng.uniform(0, 100, n), rng.uniform(-np.pi, np.pi, n)]
    )


# The long calls, each built by its own function (the tests of Ctrl-C build one at a time).
def long_cast() -> Callable[[], object]:
    """6e6 rays of up to 2,000 cells: 12 s on the 2-core machine."""
    caster = sm.RayCaster(room(), "exact", max_range=200.0, unknown="free")
    many = rays(6_000_000)
    return lambda: caster.cast_rays(many)


def long_beam() -> Callable[[], object]:
    """200,000 poses x 100 beams of up to 2,000 cells: 32 s."""
    caster = sm.RayCaster(room(), "exact", max_range=200.0, unknown="free")
    beam = sm.BeamModel(sm.BeamParams(0.7, 0.1, 0.1, 0.1, 0.2, 0.1, max_range=200.0), caster)
    scan = sm.LaserScan(np.full(100, 50.0), -np.pi / 2, np.pi / 99, 0.0, 200.0)
    poses = rays(200_000)
    return lambda: beam.log_likelihood(scan, poses, max_beams=None)


def long_em() -> Callable[[], object]:
    """3e6 readings and 300 iterations that do not converge (tolerance 0): 40 s."""
    rng = np.random.default_rng(1)
    z_exp = rng.uniform(0.5, 9.0, 3_000_000)
    z = np.clip(z_exp + rng.normal(0, 0.1, z_exp.size), 0, 10)
    return lambda: fit_beam_em(z, z_exp, 10.0, max_iterations=300, tolerance=0.0, accelerate=False)


def long_lut() -> Callable[[], object]:
    """The lut of basement_hallways_5cm at 720 headings."""
    grid = sm.OccupancyGrid.from_yaml(Path("data/maps/basement_hallways_5cm.yaml"))
    return lambda: sm.RayCaster(grid, "lut", max_range=30.0, unknown="free", theta_bins=720)


def long_calls() -> dict[str, Callable[[], object]]:
    """Calls of tens of seconds, one per kind of loop the core checks in."""
    return {
        "RayCaster.cast_rays, 6e6 rays": long_cast(),
        "BeamModel.log_likelihood, 2e5 poses x 100 beams": long_beam(),
        "fit_beam_em, 3e6 readings x 300 iterations": long_em(),
        "RayCaster(lut) build, basement, 720 bins": long_lut(),
    }


def latency(call: Callable[[], object], delay: float) -> float | None:
    """Seconds from SIGINT (sent `delay` s into the call) to KeyboardInterrupt; None if the call
    ended first."""
    sent: list[float] = []

    def fire() -> None:
        time.sleep(delay)
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=fire)
    thread.start()
    try:
        call()
    except KeyboardInterrupt:
        return time.perf_counter() - sent[0]
    finally:
        thread.join()
    return None


def hand_off_cost(rounds: int) -> dict[str, float]:
    """One call at the watching threshold (100,000 rays on an empty map) on the main thread,
    watched, and the same on a worker thread, not watched, in alternating rounds: the
    difference of the medians is what watching costs a call (wall time)."""
    caster = sm.RayCaster(room(200), "exact", max_range=2.0, unknown="free")
    near = rays(100_000) / 10
    near[:, 2] *= 10
    watched: list[float] = []
    unwatched: list[float] = []

    def timed(into: list[float]) -> None:
        start = time.perf_counter()
        caster.cast_rays(near)
        into.append(time.perf_counter() - start)

    for _ in range(rounds):
        timed(watched)
        worker = threading.Thread(target=timed, args=(unwatched,))
        worker.start()
        worker.join()
    return {
        "watched_s": statistics.median(watched),
        "unwatched_s": statistics.median(unwatched),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="signals sent per call")
    args = parser.parse_args()
    rows, result = [], {"trials": args.trials, "load_before": os.getloadavg(), "calls": {}}
    rng = np.random.default_rng(2)
    for name, call in long_calls().items():
        # Signals at random moments of the first two seconds: in the build, in the middle.
        seconds = [latency(call, d) for d in rng.uniform(0.2, 2.0, args.trials)]
        stopped = [s for s in seconds if s is not None]
        result["calls"][name] = seconds
        rows.append(
            f"| {name} | {len(stopped)}/{len(seconds)} | {1e3 * statistics.median(stopped):.0f} "
            f"| {1e3 * max(stopped):.0f} |"
        )
    cost = hand_off_cost(rounds=51)
    result["hand_off"] = cost
    extra = cost["watched_s"] - cost["unwatched_s"]
    lines = [
        "# Ctrl-C in long core calls (`python benchmarks/interrupt.py`)",
        "",
        f"Load before: {result['load_before'][0]:.2f}. SIGINT sent from a thread "
        f"{args.trials} times a call, 0.2-2 s into it; the time until the call raised "
        "KeyboardInterrupt (target 0.5 s):",
        "",
        "| call (tens of seconds uninterrupted) | stopped | median ms | max ms |",
        "|---|---|---|---|",
        *rows,
        "",
        "What watching costs a call that runs to its end: 100,000 rays (the threshold) on the "
        f"main thread, watched: {1e3 * cost['watched_s']:.2f} ms; on another thread, not "
        f"watched: {1e3 * cost['unwatched_s']:.2f} ms; difference {1e6 * extra:.0f} us "
        f"({100 * extra / cost['unwatched_s']:+.1f}%; medians of 51 alternating rounds, the "
        "shared machine's noise included). Calls under 100,000 items are never watched and "
        "pay nothing.",
    ]
    write_results("interrupt", result, lines)


if __name__ == "__main__":
    main()
