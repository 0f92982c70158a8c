"""The command line's log argument, the same for every command that reads a log: the file and,
for a bag, its LaserScan and Odometry topics; and the check of a command's output paths before
its work starts."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from .errors import InvalidArgumentError
from .io.log import read_log
from .scan import ScanLog

#: The options that name a file a command writes, and those that name one it reads.
OUTPUTS = ("out", "nav2", "ros1", "plot", "gif")
INPUTS = ("log", "map", "params", "relations", "raw", "poses")
#: What each picture option can write, by file name suffix (matplotlib's raster and vector
#: formats; Pillow's GIF).
FORMATS = {
    "plot": (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff"),
    "gif": (".gif",),
}


def add_log_argument(
    parser: Any, help: str = "a laser log: CARMEN, or a ROS 1 / ROS 2 bag", many: bool = False
) -> None:
    """``log`` (one or, with ``many``, several), ``--topic`` and ``--odometry-topic`` on
    ``parser``."""
    parser.add_argument(
        "log", help=help + (" (several: pooled)" if many else ""), nargs="+" if many else None
    )
    parser.add_argument("--topic", help="a bag's LaserScan topic (default: its only one)")
    parser.add_argument(
        "--odometry-topic",
        help="a bag's nav_msgs/Odometry topic (default: its only one, or /odom; else /tf)",
    )


def read_log_of(args: argparse.Namespace) -> ScanLog:
    """The log the command line names, with its topics where it gives them."""
    return read_log(args.log, **_topics(args))


def read_logs_of(args: argparse.Namespace) -> list[ScanLog]:
    """The logs the command line names (``add_log_argument(many=True)``), with their topics."""
    return [read_log(path, **_topics(args)) for path in args.log]


def _topics(args: argparse.Namespace) -> dict[str, str]:
    return {
        key: getattr(args, key)
        for key in ("topic", "odometry_topic")
        if getattr(args, key, None) is not None
    }


def _inputs(args: argparse.Namespace) -> dict[Path, str]:
    """The files ``args`` reads, by resolved path: a map yaml's image too."""
    named = []
    for option in INPUTS:
        value = getattr(args, option, None)
        for v in value if isinstance(value, list) else [value]:
            named += [(option, v)] if isinstance(v, str) else []
    out = {Path(v).resolve(): f"--{o}" if o != "log" else "LOG" for o, v in named}
    for option, value in named:
        if option == "map" and value.endswith((".yaml", ".yml")) and Path(value).is_file():
            try:
                image = yaml.safe_load(Path(value).read_text()).get("image")
            except (yaml.YAMLError, UnicodeDecodeError, AttributeError):
                continue  # the map reader names what is wrong with it
            if isinstance(image, str):
                out[(Path(value).parent / image).resolve()] = f"the image of --map {value}"
    return out


def check_outputs(args: argparse.Namespace) -> None:
    """Before any work: every output's folder exists, no two outputs are one file, and no
    output is one of the command's inputs (``fit --out`` onto its ``--map`` destroyed it)."""
    inputs, seen = _inputs(args), dict[Path, str]()
    for option in OUTPUTS:
        value = getattr(args, option, None)
        if not isinstance(value, str) or getattr(args, "command", None) == "demo":
            continue  # (demo's --out is a folder it makes)
        path = Path(value).resolve()
        if path in inputs:
            raise InvalidArgumentError(f"--{option} {value}: is {inputs[path]}; not overwritten")
        if path in seen:
            raise InvalidArgumentError(f"--{option} {value}: also {seen[path]}'s file")
        if not path.parent.is_dir():
            raise InvalidArgumentError(f"--{option} {value}: no folder {path.parent}")
        if option in FORMATS and path.suffix.lower() not in FORMATS[option]:
            raise InvalidArgumentError(
                f"--{option} {value}: expected a file name ending in one of {FORMATS[option]}"
            )
        seen[path] = f"--{option}"
