"""The fleet's EM on Dask (sensormodels.fleet): time per EM iteration with 1 and 2 worker
processes of one thread each on this machine, against the same EM in this process and the
single-machine fit; the bytes each iteration sends (the tasks' arguments and the sums that come
back, pickled: Dask's framing is not counted); and the estimate for a fleet of 1,000 robots x 10
hours of 40 Hz scans on 100 workers, from these measurements.

Run from the repository root: ``python benchmarks/fleet.py [--repeats 3]``. The log: FR079's
corrected log of ../shared/data (1.7 M beams) where present, else the embedded Intel log
(164,000). Writes ``benchmarks/results/fleet.{md,json}``.
"""

from __future__ import annotations

import argparse
import os
import pickle
import statistics
import sys
import time
from pathlib import Path

# One thread a worker process (set before the workers start, which inherit it): the speed-up
# with workers is then the speed-up with cores.
os.environ["RAYON_NUM_THREADS"] = "1"

import sensormodels as sm
from sensormodels import fleet, learning
from sensormodels.mapping import build_map
from sensormodels.models.beam import fit_beam_em

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import write_results

ROOT = Path(__file__).resolve().parents[1]
FR079 = ROOT.parent / "shared" / "data" / "carmen" / "freiburg-079-corrected.log.gz"
LOG = FR079 if FR079.exists() else ROOT / "data" / "carmen" / "intel-corrected.log.gz"


class Counted:
    """Wraps a runner: when its preparation (reading, casting) ended, and its passes' tasks and
    pickled bytes each way."""

    def __init__(self, runner: type) -> None:
        self.runner, self.prepared = runner, 0.0
        self.passes = self.tasks = self.sent = self.received = self.chunks = 0

    def __enter__(self) -> Counted:
        prepare, sums = self.runner.prepare, self.runner.sums

        def timed_prepare(runner, *args):
            out = prepare(runner, *args)
            self.prepared = time.perf_counter()
            return out

        def counted_sums(runner, chunks, method, *args):
            out = sums(runner, chunks, method, *args)
            # Dask: one task a worker holding chunks; here, one call a chunk.
            tasks = len(getattr(runner, "placed", None) or chunks)
            self.passes += 1
            self.chunks = len(chunks)
            self.tasks += tasks
            self.sent += tasks * len(pickle.dumps((method, args)))
            self.received += sum(len(pickle.dumps(list(r))) for r in out)
            return out

        self.saved = (prepare, sums)
        self.runner.prepare, self.runner.sums = timed_prepare, counted_sums
        return self

    def __exit__(self, *exc: object) -> None:
        self.runner.prepare, self.runner.sums = self.saved


def em_seconds(logs: list[str], client, repeats: int) -> tuple[float, int, Counted]:
    """Median seconds an EM iteration of the fleet's pooled fit of ``logs`` (from the end of
    the reading and casting to the end of the fit, over the iterations), the iterations and
    the counts of the last run."""
    times = []
    for _ in range(repeats):
        with Counted(fleet._Dask if client is not None else fleet._Local) as counted:
            result = fleet.fit(logs, client=client, group_by="pooled")
            iterations = result.groups["pooled"].iterations
            times.append((time.perf_counter() - counted.prepared) / iterations)
    return statistics.median(times), iterations, counted


def single_seconds(copies: int, repeats: int) -> tuple[float, int, int]:
    """Seconds an iteration of the single-machine pooled fit of the same readings (one
    thread, z* given), its iterations, its readings."""
    log = sm.read_log(LOG)
    data = learning.beam_data(log, build_map(log).grid)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fit = fit_beam_em([data.z] * copies, [data.z_exp] * copies, log.range_max)
        times.append((time.perf_counter() - start) / fit.iterations)
    return statistics.median(times), fit.iterations, copies * len(data)


def estimate(
    per_reading_s: float, per_task_s: float, counted: Counted, iterations: int
) -> list[str]:
    """The fleet of 1,000 robots x 10 h x 40 Hz x 360 beams on 100 workers of 16 cores of this
    machine's speed, chunks of 2^24 readings, from the measured work per reading, Dask's
    measured cost per task, and the measured passes and bytes per iteration."""
    n = 1000 * 10 * 3600 * 40 * 360
    chunk = 2**24
    chunks = -(-n // chunk)
    passes = counted.passes / iterations
    compute = per_reading_s * n / (100 * 16)
    scheduler = passes * 100 * per_task_s  # one task a worker a pass
    sent = counted.sent / counted.tasks * 100 * passes  # a task's arguments, a worker a pass
    back = counted.received / counted.passes / counted.chunks * chunks * passes
    memory = n * 32 / 100  # z, z*, and the kept hit and short responsibilities: 4 float64
    return [
        f"- readings: {n:.3g} (1,000 robots x 10 h x 40 Hz x 360 beams); {chunks:,} chunks of "
        f"{chunk:,}; memory {memory / 1e9:,.0f} GB a worker (z, z*, two responsibilities: 32 B a "
        "reading; at 128 GB a worker the fleet needs 130 workers, or float32 storage, or the "
        "responsibilities remade at each pass, about 3x the work)",
        f"- work an iteration: {passes:.1f} passes x {per_reading_s * 1e9:.1f} ns a reading a "
        f"pass on one core (measured here, the E-step's pass the dearest) -> about "
        f"{compute * passes:,.0f} s on 1,600 cores",
        f"- the scheduler: one task a worker a pass, {passes * 100:,.0f} tasks an iteration at "
        f"{per_task_s * 1e3:.1f} ms each (a pass's cost measured here, every task through one "
        f"scheduler) -> {scheduler:,.0f} s, against {compute * passes:,.0f} s of work",
        f"- network an iteration: {sent / 1e6:,.1f} MB of tasks out, {back / 1e6:,.1f} MB of sums "
        "back, plus Dask's framing (a few hundred bytes a task): nothing against the data, which "
        "never moves after the first read",
    ]


def main() -> None:
    from dask.distributed import Client, LocalCluster

    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--copies", type=int, default=16, help="the log pooled this many times")
    args = parser.parse_args()
    load = tuple(round(v, 2) for v in os.getloadavg())
    rows: dict[str, dict[str, float]] = {}
    for copies in (1, args.copies):
        logs = [str(LOG)] * copies
        single, iterations, readings = single_seconds(copies, args.repeats)
        row = {"single-machine fit (fit_beam_em)": single}
        row["fleet, in this process"], _, counted = em_seconds(logs, None, args.repeats)
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=":0") as c:
                with Client(c) as client:
                    row[f"fleet, {workers} worker(s)"], _, counted = em_seconds(
                        logs, client, args.repeats
                    )
        rows[f"{readings:,} readings"] = row
    passes = counted.passes / iterations
    per_reading = row["fleet, in this process"] / passes / readings
    per_task = (row["fleet, 1 worker(s)"] - row["fleet, in this process"]) / passes
    lines = [
        f"# The fleet's EM on Dask ({time.strftime('%Y-%m-%d')})",
        "",
        f"`python benchmarks/fleet.py --repeats {args.repeats} --copies {args.copies}`: "
        f"{LOG.name} pooled once and {args.copies} times (each copy read and cast on a worker), "
        f"{iterations} SQUAREM iterations; one thread a process (RAYON_NUM_THREADS=1); seconds "
        "an iteration from the end of the reading and casting to the end of the fit, medians "
        f"of {args.repeats} runs; load average before {load}.",
        "",
        "| readings | run | seconds an iteration | against 1 worker |",
        "|---|---|---|---|",
    ]
    for size, row in rows.items():
        one = row["fleet, 1 worker(s)"]
        lines += [f"| {size} | {k} | {v:.3f} | {one / v:.2f}x |" for k, v in row.items()]
    lines += [
        "",
        f"An iteration: {passes:.1f} passes over the chunks (E-steps, and the sigma and lambda "
        f"steps' passes), {counted.tasks / iterations:.0f} tasks; "
        f"{counted.sent / iterations / 1e3:.1f} KB of tasks' arguments out and "
        f"{counted.received / iterations / 1e3:.1f} KB of sums back (pickled), at "
        f"{args.copies} copies.",
        "",
        "## A fleet, on paper",
        "",
        f"Dask's cost a pass (1 worker, one task a pass, against this process, at "
        f"{args.copies} copies): {per_task * 1e3:.2f} ms.",
        "",
        *estimate(per_reading, per_task, counted, iterations),
    ]
    result = {"rows": rows, "passes_per_iteration": passes, "load_before": load}
    write_results("fleet", result, lines)


if __name__ == "__main__":
    main()
