"""``sensormodels benchmark relations``: a log's trajectory, or a pairwise matcher, scored by
the SLAM benchmark's relations (:mod:`sensormodels.evaluation.relations`)."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from .cli_args import add_log_argument, read_log_of
from .errors import InvalidArgumentError
from .evaluation.relations import (
    key_to_raw,
    key_to_scans,
    read_relations,
    relation_errors,
    score_relations,
    summary,
)
from .geometry import relative, wrap_angle
from .icp import point_to_line
from .io.log import read_log
from .matching import match_scans

#: The relations the pairwise methods are scored on: those whose odometry guess is within
#: these (m, rad) of the relation (local ones, inside a matcher's search window).
LOCAL = (0.3, np.radians(10))


def _reference(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """The log's own poses scored; a corrected log through its raw log (``--raw``)."""
    if args.raw is None:
        if log.poses is None:
            raise InvalidArgumentError(f"{log.source}: no poses to score")
        return score_relations(log, log.poses, relations)
    raw = read_log(args.raw)
    index = key_to_raw(log, raw)
    trajectory = np.full((len(raw), 3), np.nan)
    trajectory[index[index >= 0]] = log.poses[index >= 0]
    return score_relations(raw, trajectory, relations) | {"keyed_scans": int((index >= 0).sum())}


def _pairwise(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """The matcher and point-to-line ICP from the odometry guess on the local relations (up
    to ``--pairs`` of them, spread evenly)."""
    if log.poses is None:
        raise InvalidArgumentError(f"{log.source}: no odometry poses to guess from")
    i, j = key_to_scans(relations, log.stamps)
    ok = np.flatnonzero((i >= 0) & (j >= 0))
    guess = relative(log.poses[i[ok]], log.poses[j[ok]])
    off = relative(guess, relations.motion[ok])
    local = ok[
        (np.hypot(off[:, 0], off[:, 1]) < LOCAL[0]) & (np.abs(wrap_angle(off[:, 2])) < LOCAL[1])
    ]
    if args.pairs is not None:
        local = local[
            np.unique(np.linspace(0, len(local) - 1, min(args.pairs, len(local))).astype(int))
        ]
    ours, icp, seconds = [], [], 0.0
    for k in local:
        a, b = log.scan(int(i[k])), log.scan(int(j[k]))
        g = relative(log.poses[i[k]], log.poses[j[k]])
        t = time.process_time()
        ours.append(match_scans(a, b, g, log.sensor_pose).pose)
        seconds += time.process_time() - t
        icp.append(point_to_line(a, b, g, log.sensor_pose))
    out: dict[str, Any] = {"relations": len(local)}
    for name, poses in (("matcher", ours), ("icp", icp)):
        t_err, r_err = _pair_errors(np.array(poses), relations.motion[local])
        part = {"translation_error_m": summary(t_err), "rotation_error_rad": summary(r_err)}
        out |= part if name == "matcher" else {"icp": part}
    return out | {"ms_per_scan": 1e3 * seconds / max(len(local), 1)}


def _pair_errors(estimated: np.ndarray, motion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's error: its estimated motion as a two-pose trajectory against the relation."""
    index = np.arange(len(estimated))
    origins = np.zeros((len(estimated), 3))
    trajectory = np.concatenate([origins, estimated])
    return relation_errors(trajectory, index, index + len(estimated), motion)


def cmd_relations(args: argparse.Namespace) -> dict[str, Any]:
    if args.pairs is not None and args.pairs < 1:
        raise InvalidArgumentError(f"--pairs: {args.pairs}; expected an integer >= 1")
    log, relations = read_log_of(args), read_relations(args.relations)
    method = _reference if args.method == "reference" else _pairwise
    return {"method": args.method} | method(args, log, relations)


def add_benchmark(sub: Any, run: Any) -> None:
    """The ``benchmark`` command."""
    bench = sub.add_parser("benchmark", help="scored against benchmark ground truth")
    actions = bench.add_subparsers(dest="action", required=True)
    p = actions.add_parser("relations", help="the SLAM benchmark's relation error")
    add_log_argument(p, "a raw benchmark log (or a corrected one, with --raw for reference)")
    p.add_argument("--relations", required=True, help="the benchmark's .relations file")
    p.add_argument(
        "--method",
        choices=("pairwise", "reference"),
        default="reference",
        help="reference: the log's poses; pairwise: the scan matcher and point-to-line ICP "
        "from the odometry guess on the local relations",
    )
    p.add_argument("--raw", help="the raw log a corrected LOG is keyed to (reference)")
    p.add_argument("--pairs", type=int, help="pairwise: at most this many relations")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run(cmd_relations))
