"""Ctrl-C stops a long call into the Rust core (issue 21, item 5): the main thread watches
Python's signals while the core works and the core checks between chunks. Each call here would
run for tens of seconds; the signal must end it within a few seconds (the latency itself, about
50 ms, is measured in benchmarks/interrupt.py, not asserted here). Calls on other threads are
not stopped: only the main thread sees KeyboardInterrupt."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import sensormodels as sm
from sensormodels import cli

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import interrupt

# An eighth of the shortest call's length without the signal here (cast: 12 s), so that a
# call that ran to its end fails on a machine 3x faster; 30x the latency at a load of 2.
LATENCY_LIMIT = 1.5
DELAY = 0.3


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT by os.kill is POSIX")
@pytest.mark.parametrize(
    "make",
    [interrupt.long_cast, interrupt.long_beam, interrupt.long_em],
    ids=["cast", "beam", "em"],
)
def test_ctrl_c_stops_a_long_core_call(make: Callable[[], Callable[[], object]]) -> None:
    seconds = interrupt.latency(make(), DELAY)
    assert seconds is not None, "the call ended before the signal"
    assert seconds < LATENCY_LIMIT, f"stopped {seconds:.2f} s after the signal"


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT by os.kill is POSIX")
def test_a_call_on_another_thread_runs_to_its_end() -> None:
    """Ctrl-C is the main thread's: a worker thread's call in flight finishes with its result."""
    caster = sm.RayCaster(interrupt.room(), "exact", max_range=200.0, unknown="free")
    rays = interrupt.rays(300_000)
    expected = caster.cast_rays(rays)
    results: list[np.ndarray] = []
    worker = threading.Thread(target=lambda: results.append(caster.cast_rays(rays)))
    worker.start()
    try:
        assert interrupt.latency(lambda: time.sleep(30), 0.05) is not None
    finally:
        worker.join()
    np.testing.assert_array_equal(results[0], expected)


LOG = Path(__file__).parent.parent / "data" / "carmen" / "intel-corrected.log.gz"
CHILD = """
import sys
from sensormodels import cli
print("ready", flush=True)
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT by os.kill is POSIX")
def test_ctrl_c_in_a_command_exits_130_with_one_line(tmp_path: Path) -> None:
    """The whole path in a child process: SIGINT while `map build` works (at 1 cm, some
    10 s) ends it with the shell's status for SIGINT, the one line `interrupted`, no traceback
    and no output."""
    out = tmp_path / "map.yaml"
    args = ["map", "build", str(LOG), "--resolution", "0.01", "--out", str(out)]
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline() == "ready\n"
    time.sleep(1.5)
    child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=60)
    assert child.returncode == cli.INTERRUPTED == 130, stderr
    assert stderr.strip().splitlines()[-1:] == ["interrupted"], stderr
    assert "Traceback" not in stderr
    assert not out.exists() and not out.with_suffix(".png").exists()
