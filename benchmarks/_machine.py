"""The machine a benchmark ran on, recorded next to its results, the timing helper, and a
benchmark's child process with a pool of its own size."""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any


def machine() -> dict[str, str | int | None]:
    """CPU model, core count, OS, Python and rustc versions."""
    cpu = platform.processor() or None
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(
                (line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu
            )
    except OSError:
        pass
    try:
        rustc = subprocess.run(
            ["rustc", "--version"], capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        rustc = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "rustc": rustc,
    }


def in_pool(script: str, threads: int, *args: str) -> Any:
    """What ``script`` run with ``args`` prints as JSON on its last line, in a process whose
    pool has ``threads`` threads (rayon reads RAYON_NUM_THREADS once, at the pool's first use,
    so a second pool size needs a second process)."""
    env = os.environ | {"RAYON_NUM_THREADS": str(threads)}
    argv = [sys.executable, script, *args]
    out = subprocess.run(argv, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def median_seconds(
    run: Callable[[], object], repeats: int, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Median time of ``repeats`` calls (the machine is shared and noisy): wall time, or CPU
    time with ``clock=time.process_time``."""
    times = []
    for _ in range(repeats):
        start = clock()
        run()
        times.append(clock() - start)
    return statistics.median(times)


def write_results(name: str, result: dict, lines: list[str]) -> None:
    """``benchmarks/results/<name>.json`` (the result with the machine and the load after the
    run added) and ``<name>.md`` (the lines), and the lines printed."""
    import json
    from pathlib import Path

    result = {"machine": machine(), **result, "load_after": os.getloadavg()}
    out = Path(__file__).resolve().parent / "results"
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
