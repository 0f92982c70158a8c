"""Fuzzing the readers: mutated copies of real files through every reader of the library. Each
run must end in a result or in the readers' error, a FileFormatError naming the file (or
FileNotFoundError naming a file the mutant points to); any other exception, the project's other
errors too (a reader's input is a file, not an argument), and any warning, is a finding, and a
crash or an
abort would end this script. Writes ``docs/fuzz.md``.

Run from the repository root: ``python docs/fuzz.py [--executions N] [--seed S]`` (default 20,000
a reader). ``tests/test_fuzz.py`` runs the same harness for a few hundred executions each.

Mutations (numpy's generator, seeded): flip bits, overwrite bytes with random or telling ones
(0, 255, newline, digits, minus, dot), insert random bytes, delete or duplicate a span, cut the
file short, and in text files replace a number by nan, inf, -1, 0, 1e308 or 10**30. The seeds
are the project's own files (``data/``), cut to a size a reader takes in milliseconds; the ROS 1
bag is a standard one written with rosbags (the project's 1.2 bag takes 0.16 s a read, and cut
short it is no longer a bag: its header points at an index at its end).
"""

from __future__ import annotations

import argparse
import gzip
import re
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import sensormodels as sm
from sensormodels.evaluation.relations import read_relations
from sensormodels.io.amcl import read_amcl, write_amcl
from sensormodels.io.bag import read_bag
from sensormodels.io.map_server import read_map
from sensormodels.io.sonar import read_udacity8

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
OUT = ROOT / "docs" / "fuzz.md"
TELLING = b"\x00\xff\n9-.0 "
NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")
STRANGE_NUMBERS = (b"nan", b"inf", b"-1", b"0", b"1e308", b"1" + b"0" * 30)


def mutate(data: bytes, rng: np.random.Generator, text: bool) -> bytes:
    """One to four mutations of ``data``."""
    out = bytearray(data)
    for _ in range(int(rng.integers(1, 5))):
        kind = int(rng.integers(0, 8 if text else 7))
        at = int(rng.integers(0, max(len(out), 1)))
        span = int(rng.integers(1, 64))
        if kind == 0 and out:
            out[min(at, len(out) - 1)] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1 and out:
            out[min(at, len(out) - 1)] = TELLING[int(rng.integers(0, len(TELLING)))]
        elif kind == 2:
            out[at:at] = rng.integers(0, 256, span, dtype=np.uint8).tobytes()
        elif kind == 3:
            del out[at : at + span]
        elif kind == 4:
            out[at:at] = out[at : at + span]
        elif kind == 5:
            del out[at:]
        elif kind == 6 and out:
            out[min(at, len(out) - 1)] = int(rng.integers(0, 256))
        elif kind == 7:
            numbers = list(NUMBER.finditer(out))
            if numbers:
                m = numbers[int(rng.integers(0, len(numbers)))]
                pick = STRANGE_NUMBERS[int(rng.integers(0, len(STRANGE_NUMBERS)))]
                out[m.start() : m.end()] = pick
    return bytes(out)


@dataclass
class Target:
    """A reader, the seed it mutates and the file name it reads the mutant under."""

    name: str
    seed: bytes
    suffix: str
    read: Callable[[Path], object]
    text: bool = True


def _carmen(path: Path, scans: int) -> bytes:
    """The log's lines up to its ``scans``-th laser record."""
    lines, seen = [], 0
    with gzip.open(path, "rb") as f:
        for line in f:
            lines.append(line)
            seen += line.startswith((b"FLASER", b"ROBOTLASER1"))
            if seen == scans:
                break
    return b"".join(lines)


def _standard_bag(out: Path, scans: int) -> bytes:
    """A standard ROS 1 bag (rosbags' writer) of ``scans`` LaserScans of 30 beams."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    kind = "sensor_msgs/msg/LaserScan"
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    with Writer(out) as writer:
        conn = writer.add_connection("/scan", kind, typestore=store)
        for k in range(scans):
            msg = store.types[kind](
                header=header(seq=k, stamp=stamp(sec=10 + k, nanosec=0), frame_id="laser"),
                angle_min=-1.5, angle_max=1.5, angle_increment=0.1, time_increment=0.0,
                scan_time=0.1, range_min=0.1, range_max=10.0,
                ranges=np.linspace(1.0, 3.0, 31, dtype=np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )  # fmt: skip
            writer.write(conn, (10 + k) * 10**9, store.serialize_ros1(msg, kind))
    return out.read_bytes()


def targets(folder: Path) -> list[Target]:
    """The readers and their seeds; fixed companions (a map's image, the sonar poses) in
    ``folder``."""
    carmen = _carmen(DATA / "carmen" / "intel-corrected.log.gz", 20)
    image = folder / "lse_arena.pgm"
    image.write_bytes((DATA / "maps" / "lse_arena.pgm").read_bytes())
    yaml_text = (DATA / "maps" / "lse_arena.yaml").read_text()
    yaml_seed = re.sub(r"image:.*", f"image: {image}", yaml_text).encode()
    fixed_yaml = folder / "fixed.yaml"
    poses = folder / "poses.txt"
    poses.write_bytes((DATA / "sonar" / "udacity8_poses.txt").read_bytes())
    params = folder / "seed_amcl.yaml"
    write_amcl(params, sm.io.amcl.settings_for(sm.LikelihoodFieldParams(0.9, 0.1, 0.05, 30.0)))

    written: list[Path] = []

    def read_image(path: Path) -> object:
        # The yaml is rewritten only when the image's path changes: a fuzzer feeds one path.
        if written != [path]:
            fixed_yaml.write_text(re.sub(r"image:.*", f"image: {path}", yaml_text))
            written[:] = [path]
        return read_map(fixed_yaml)

    relations = b"".join(
        b"%.6f %.6f %.4f %.4f 0 0 0 %.4f\n" % (10 + k, 11 + k, 0.3 * k, -0.1, 0.05)
        for k in range(20)
    )
    measurements = (DATA / "sonar" / "udacity8_measurement.txt").read_bytes()
    return [
        Target("CARMEN log", carmen, ".log", sm.io.log.read_log),
        Target("CARMEN log, gzip", gzip.compress(carmen), ".log.gz", sm.io.log.read_log, False),
        Target("map yaml", yaml_seed, ".yaml", read_map),
        Target("map image, PGM", image.read_bytes(), ".pgm", read_image, False),
        Target(
            "map image, PNG",
            (DATA / "maps" / "synthetic.map.png").read_bytes(),
            ".png",
            read_image,
            False,
        ),
        Target(
            "ROS 1 bag, standard", _standard_bag(folder / "seed.bag", 5), ".bag", read_bag, False
        ),
        Target("amcl parameter file", params.read_bytes(), ".yaml", lambda p: read_amcl(p, 30.0)),
        Target("benchmark relations", relations, ".relations", read_relations),
        Target("sonar, udacity8", measurements, ".txt", lambda p: read_udacity8(p, poses)),
    ]


@dataclass
class Outcome:
    """What the runs of one reader ended in."""

    executions: int = 0
    results: int = 0
    errors: Counter = field(default_factory=Counter)
    findings: list[str] = field(default_factory=list)
    seconds: float = 0.0


def fuzz(target: Target, executions: int, seed: int, folder: Path) -> Outcome:
    """``executions`` mutants of the target's seed through its reader."""
    rng = np.random.default_rng(seed)
    outcome = Outcome()
    path = folder / f"mutant{target.suffix}"
    start = time.perf_counter()
    with warnings.catch_warnings():
        # A warning printed is output the user did not ask for: a finding too.
        warnings.simplefilter("error")
        _run(target, executions, rng, path, outcome)
    outcome.seconds = time.perf_counter() - start
    return outcome


def _run(
    target: Target, executions: int, rng: np.random.Generator, path: Path, outcome: Outcome
) -> None:
    for k in range(executions):
        path.write_bytes(mutate(target.seed, rng, target.text))
        try:
            target.read(path)
            outcome.results += 1
        except (sm.FileFormatError, FileNotFoundError) as exc:
            # A missing file (a map's image) is Python's own error, naming the path.
            outcome.errors[type(exc).__name__] += 1
        except Exception as exc:  # every other exception is what this looks for
            where = traceback.extract_tb(exc.__traceback__)[-1]
            outcome.findings.append(
                f"execution {k}: {type(exc).__name__}: {str(exc)[:120]} "
                f"({Path(where.filename).name}:{where.lineno})"
            )
        outcome.executions += 1


def report(rows: list[tuple[Target, Outcome]], executions: int, seed: int) -> None:
    lines = [
        "# Fuzzing the readers",
        "",
        f"`python docs/fuzz.py --executions {executions} --seed {seed}` "
        f"({time.strftime('%Y-%m-%d')}). "
        "Mutated copies of the project's files through each reader (the script's notes give "
        "the mutations): every run must end in a result or in one of the project's errors; "
        "anything else is a finding. The coverage-guided runs of a million executions a "
        "target (atheris for these readers, cargo-fuzz for the Rust core) are in "
        "[fuzz_long_runs.md](fuzz_long_runs.md).",
        "",
        "| reader | executions | results | project errors | other exceptions | s |",
        "|---|---|---|---|---|---|",
    ]
    for target, o in rows:
        errors = ", ".join(f"{k} {v}" for k, v in o.errors.most_common()) or "-"
        lines.append(
            f"| {target.name} | {o.executions:,} | {o.results:,} | {errors} | "
            f"{len(o.findings)} | {o.seconds:.0f} |"
        )
    findings = [f"- {t.name}: {f}" for t, o in rows for f in o.findings[:5]]
    lines += ["", "Findings (the first five a reader):" if findings else "No findings."]
    lines += findings
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--executions", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for target in targets(Path(tmp)):
            outcome = fuzz(target, args.executions, args.seed, Path(tmp))
            print(target.name, outcome.executions, len(outcome.findings), flush=True)
            rows.append((target, outcome))
    report(rows, args.executions, args.seed)
    sys.exit(1 if any(o.findings for _, o in rows) else 0)


if __name__ == "__main__":
    main()
