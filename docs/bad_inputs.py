"""Bad input on purpose: what each command and public function answers. Writes
``docs/bad_inputs.md``.

Run from the repository root: ``python docs/bad_inputs.py``. Each case makes its files in a
temporary folder, runs one command (in-process, :func:`sensormodels.cli.main`) or one call, and
records the exit status or the exception's type and its message's first line. A case answers
well when the status is 2 (usage) or 3 (data), or the exception is the project's own, and no
traceback is printed. Every case runs under an address-space limit of 4 GiB (``RLIMIT_AS``, as
``ulimit -v``; ``--address-space 0`` for none): an input that would make a call allocate
without asking first ends this script instead of answering.
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import resource
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

import sensormodels as sm
from sensormodels.cli import main
from sensormodels.localization import MonteCarloLocalization

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT

DATA = ROOT / "data"
LOG = str(DATA / "carmen" / "intel-corrected.log.gz")
MAP_YAML = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"


def _map(tmp: Path, yaml_text: str = MAP_YAML, image: bytes | None = None) -> str:
    (tmp / "m.pgm").write_bytes(image if image is not None else b"P5\n2 2\n255\n\xfe\xfe\x00\xcd")
    (tmp / "m.yaml").write_bytes(yaml_text.encode("latin-1"))
    return str(tmp / "m.yaml")


def _file(tmp: Path, name: str, content: bytes) -> str:
    (tmp / name).write_bytes(content)
    return str(tmp / name)


def _corrupt_gzip() -> bytes:
    packed = bytearray(gzip.compress(b"FLASER 3 1 1 1 0 0 0 0 0 0 1.0 h 1.0\n" * 1000))
    packed[30] ^= 0xFF
    packed[40] ^= 0xFF
    return bytes(packed)


#: (what, the command line given the temporary folder).
COMMANDS: list[tuple[str, Callable[[Path], list[str]]]] = [
    ("map yaml not UTF-8", lambda t: ["map", "info", _map(t, MAP_YAML + "# caf\xe9\n")]),
    ("map yaml negate: abc", lambda t: ["map", "info", _map(t, MAP_YAML + "negate: abc\n")]),
    (
        "map yaml origin: [null, 0, 0]",
        lambda t: ["map", "info", _map(t, MAP_YAML.replace("[0, 0, 0]", "[null, 0, 0]"))],
    ),
    (
        "map image declaring 200,000 x 200,000 pixels",
        lambda t: ["map", "info", _map(t, image=b"P5\n200000 200000\n255\n" + bytes(1000))],
    ),
    ("map image with a bad PGM header", lambda t: ["map", "info", _map(t, image=b"P5\n2 x\n")]),
    (
        "map image: a PNG cut inside its header",
        lambda t: ["map", "info", _map(t, image=b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR")],
    ),
    ("map yaml missing", lambda t: ["map", "info", str(t / "none.yaml")]),
    (
        "CARMEN log, corrupt gzip stream",
        lambda t: ["log", "info", _file(t, "a.log.gz", _corrupt_gzip())],
    ),
    (
        "CARMEN log, every reading NaN",
        lambda t: ["log", "info", _file(t, "a.log", b"FLASER 3 nan nan nan 0 0 0 0 0 0 1 h 1\n")],
    ),
    (
        "CARMEN log, zero beams",
        lambda t: ["log", "info", _file(t, "a.log", b"FLASER 0 0 0 0 0 0 0 1 h 1\n")],
    ),
    (
        "CARMEN log, negative beam count",
        lambda t: ["log", "info", _file(t, "a.log", b"FLASER -2 1 2 3 4 5 6 7 8 9 h 1\n")],
    ),
    ("not a bag", lambda t: ["log", "info", _file(t, "a.bag", b"#ROSBAG V2.0\nrubbish")]),
    (
        "bag, a --topic it lacks",
        lambda t: [
            "log",
            "info",
            str(DATA / "bags" / "laser_scan_matcher_demo.bag"),
            "--topic",
            "/x",
        ],
    ),
    (
        "--params not valid yaml",
        lambda t: ["score", LOG, "--map", _map(t), "--params", _file(t, "p.yaml", b"a: [\n")],
    ),
    (
        "--params max_beams: 2.5",
        lambda t: [
            "score",
            LOG,
            "--map",
            _map(t),
            "--params",
            _file(t, "p.yaml", b"laser_model_type: beam\nmax_beams: 2.5\n"),
        ],
    ),
    (
        "map build --resolution 1e-5",
        lambda t: ["map", "build", LOG, "--out", str(t / "x.yaml"), "--resolution", "1e-5"],
    ),
    ("match --scans -1", lambda t: ["match", LOG, "--scans", "-1"]),
    ("fit --plot x.xyz", lambda t: ["fit", LOG, "--map", _map(t), "--plot", str(t / "x.xyz")]),
    (
        "fit --out onto its --map",
        lambda t: ["fit", LOG, "--map", _map(t), "--out", str(t / "m.yaml")],
    ),
    (
        "fit --out onto the map's image",
        lambda t: ["fit", LOG, "--map", _map(t), "--out", str(t / "m.pgm")],
    ),
    (
        "localize --plot into a missing folder",
        lambda t: ["localize", LOG, "--map", _map(t), "--plot", str(t / "missing" / "x.png")],
    ),
    (
        "fit on a map the log does not lie in",
        lambda t: ["fit", LOG, "--map", str(DATA / "maps" / "lse_arena.yaml")],
    ),
    (
        "fit on a bag without poses",
        lambda t: ["fit", str(DATA / "bags" / "laser_scan_matcher_demo.bag"), "--map", _map(t)],
    ),
    (
        "tune a bag without odometry",
        lambda t: ["tune", str(DATA / "bags" / "laser_scan_matcher_demo.bag"), "--map", _map(t)],
    ),
]


def _grid() -> sm.OccupancyGrid:
    return sm.OccupancyGrid(np.zeros((20, 20), dtype=np.int8), 0.05)


def _field() -> sm.LikelihoodFieldModel:
    return sm.LikelihoodFieldModel(_grid(), sm.LikelihoodFieldParams(0.9, 0.1, 0.1, 10.0, 1.0))


def _filter(**settings: object) -> object:
    return MonteCarloLocalization(_grid(), _field(), sm.OdometryMotionModel(), 10, **settings)


def _scan() -> sm.LaserScan:
    return sm.LaserScan.from_angles(np.ones(3), [-0.1, 0.0, 0.1], range_min=0.0, range_max=10.0)


#: (what, the call).
CALLS: list[tuple[str, Callable[[], object]]] = [
    ("RayCaster.cast, complex poses", lambda: sm.RayCaster(_grid()).cast([[1j, 0, 0]], [0.0])),
    ("RayCaster.cast, string poses", lambda: sm.RayCaster(_grid()).cast([["1", "0", "0"]], [0.0])),
    (
        "RayCaster.cast, output over memory_limit",
        lambda: sm.RayCaster(_grid(), memory_limit=10_000).cast(np.zeros((100, 3)), np.zeros(180)),
    ),
    ("RayCaster cddt, theta_bins 10**7", lambda: sm.RayCaster(_grid(), "cddt", theta_bins=10**7)),
    ("RayCaster, theta_bins 2.5", lambda: sm.RayCaster(_grid(), "lut", theta_bins=2.5)),
    ("SonarCone, theta_bins 2.5", lambda: sm.SonarCone(_grid(), 0.5, 5.0, theta_bins=2.5)),
    ("MonteCarloLocalization, tempering NaN", lambda: _filter(tempering=float("nan"))),
    ("MonteCarloLocalization, tempering 0", lambda: _filter(tempering=0.0)),
    ("MonteCarloLocalization, max_beams 0", lambda: _filter(max_beams=0)),
    ("MonteCarloLocalization, max_beams 2.5", lambda: _filter(max_beams=2.5)),
    (
        "likelihood field log_likelihood, max_beams 2.5",
        lambda: _field().log_likelihood(_scan(), np.zeros((1, 3)), max_beams=2.5),
    ),
    (
        "likelihood field nav2_weights, NaN pose",
        lambda: _field().nav2_weights(_scan(), [[np.nan, 0.0, 0.0]]),
    ),
]


def _run_command(argv: Callable[[Path], list[str]]) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        args = argv(Path(tmp))
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                status: object = main(args)
            except BaseException as exc:
                status = f"escaped: {type(exc).__name__}"
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    message = next(
        (line for line in lines if line.startswith("error:")), lines[-1] if lines else ""
    )
    return f"{status} | {message.replace('|', '/').replace(tmp, '…')[:160]}"


def _run_call(call: Callable[[], object]) -> str:
    try:
        value = call()
    except sm.SensorModelsError as exc:
        return f"{type(exc).__name__} | {str(exc).splitlines()[0][:160]}"
    except BaseException as exc:
        return f"escaped: {type(exc).__name__} | {str(exc)[:160]}"
    shown = np.array2string(np.asarray(value), threshold=4) if isinstance(value, np.ndarray) else ""
    return f"returned | {shown}"


def main_report() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--address-space", type=float, default=4.0, help="GiB; 0: no limit")
    gib = parser.parse_args().address_space
    if gib > 0:
        limit = int(gib * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    lines = [
        "# Bad input: what each command and function answers",
        "",
        "`python docs/bad_inputs.py`. Commands: exit status (2 usage, 3 data) and the error "
        "line; calls: the exception and its message, or what was returned. Run under an "
        f"address-space limit of {gib:g} GiB (RLIMIT_AS; 0: none). Every public function "
        "and method with each argument replaced by twelve bad values: "
        "[bad_arguments.md](bad_arguments.md).",
        "",
        "| input | answer | message |",
        "|---|---|---|",
    ]
    for what, argv in COMMANDS:
        lines.append(f"| `sensormodels` {what} | {_run_command(argv)} |")
        print(lines[-1], flush=True)
    for what, call in CALLS:
        lines.append(f"| {what} | {_run_call(call)} |")
        print(lines[-1], flush=True)
    (ROOT / "docs" / "bad_inputs.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main_report()
