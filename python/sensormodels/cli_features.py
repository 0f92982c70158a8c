"""``sensormodels features LOG [--scan I] [--json] [--plot out.png]``: lines, corners and doors
of a log's scans."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .cli_args import add_log_argument, read_log_of
from .errors import InvalidArgumentError
from .features import LINE_COLUMNS, ScanFeatures, extract_features
from .io.files import atomic
from .scan import LaserScan


def _entry(index: int, f: ScanFeatures) -> dict[str, Any]:
    lines = [dict(zip(LINE_COLUMNS, map(float, row), strict=True)) for row in f.lines]
    corners = [
        dict(zip(("x", "y", "angle", "line_a", "line_b"), map(float, r), strict=True))
        for r in f.corners
    ]
    doors = [
        dict(zip(("x", "y", "width", "line_a", "line_b"), map(float, r), strict=True))
        for r in f.doors
    ]
    return {
        "scan": index,
        **f.counts(),
        "points": f.points,
        "features": {"lines": lines, "corners": corners, "doors": doors},
    }


def _plot(scan: LaserScan, f: ScanFeatures, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    ok = np.isfinite(scan.ranges)
    ax.plot(
        scan.ranges[ok] * np.cos(scan.angles[ok]),
        scan.ranges[ok] * np.sin(scan.angles[ok]),
        ".",
        ms=2,
        color="0.6",
        label="beams",
    )
    for k, row in enumerate(f.lines):
        ax.plot(
            row[[5, 7]], row[[6, 8]], "-", color="tab:blue", lw=2, label="lines" if k == 0 else None
        )
    if len(f.corners):
        ax.plot(f.corners[:, 0], f.corners[:, 1], "s", color="tab:red", label="corners")
    if len(f.doors):
        ax.plot(f.doors[:, 0], f.doors[:, 1], "D", color="tab:green", ms=8, label="doors")
    ax.plot(0, 0, "k^")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def cmd_features(args: argparse.Namespace) -> dict[str, Any]:
    log = read_log_of(args)
    if args.scan is not None and not 0 <= args.scan < len(log):
        raise InvalidArgumentError(f"--scan: {args.scan}; the log has scans 0..{len(log) - 1}")
    picks = range(len(log)) if args.scan is None else [args.scan]
    found = {i: extract_features(log.scan(i)) for i in picks}
    if args.plot:
        first = next(iter(found))
        _plot(log.scan(first), found[first], args.plot, f"{args.log}, scan {first}")
    entries = [_entry(i, f) for i, f in found.items()]
    totals = {k: sum(e[k] for e in entries) for k in ("lines", "corners", "doors")}
    out: dict[str, Any] = {"scans": len(entries), **totals}
    if args.json or args.scan is not None:
        out["per_scan"] = entries
    return out


def add_features(sub: Any, run: Any) -> None:
    """The ``features`` command."""
    p = sub.add_parser("features", help="lines, corners and doors of a log's scans")
    add_log_argument(p)
    p.add_argument("--scan", type=int, help="only this scan (0-based)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", help="draw the (first) scan's features to this image")
    p.set_defaults(func=run(cmd_features))
