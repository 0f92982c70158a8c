"""The command line's log argument, the same for every command that reads a log: the file and,
for a bag, its LaserScan and Odometry topics."""

from __future__ import annotations

import argparse
from typing import Any

from .io.log import read_log
from .scan import ScanLog


def add_log_argument(
    parser: Any, help: str = "a laser log: CARMEN, or a ROS 1 / ROS 2 bag"
) -> None:
    """``log``, ``--topic`` and ``--odometry-topic`` on ``parser``."""
    parser.add_argument("log", help=help)
    parser.add_argument("--topic", help="a bag's LaserScan topic (default: its only one)")
    parser.add_argument(
        "--odometry-topic",
        help="a bag's nav_msgs/Odometry topic (default: its only one, or /odom; else /tf)",
    )


def read_log_of(args: argparse.Namespace) -> ScanLog:
    """The log the command line names, with its topics where it gives them."""
    options = {
        key: getattr(args, key)
        for key in ("topic", "odometry_topic")
        if getattr(args, key, None) is not None
    }
    return read_log(args.log, **options)
