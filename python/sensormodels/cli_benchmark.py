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
    key_to_scans,
    motion_errors,
    on_raw,
    read_relations,
    score_relations,
    summary,
)
from .geometry import relative
from .icp import point_to_fitted_line, point_to_line, point_to_polyline
from .io.files import atomic
from .io.log import read_log
from .matching import KEYFRAMES, MATCH_RANGE, local_map_odometry, match_scans, within
from .scan import key_to_raw, raw_robot_poses, spread

#: The relations the pairwise methods are scored on: those whose odometry guess is within
#: these (m, rad) of the relation (local ones, inside a matcher's search window).
LOCAL = (0.3, np.radians(10))


def _reference(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """The log's own poses scored; a corrected log through its raw log (``--raw``)."""
    if log.poses is None:
        raise InvalidArgumentError(f"{log.source}: no poses to score")
    if args.raw is None:
        _write_trajectory(args.out, log, log.poses)
        return score_relations(log, log.poses, relations)
    raw = read_log(args.raw)
    keys = key_to_raw(log, raw)
    trajectory = on_raw(raw_robot_poses(log, raw), keys, raw)
    _write_trajectory(args.out, raw, trajectory)
    return score_relations(raw, trajectory, relations) | {"keyed_scans": int((keys >= 0).sum())}


def _write_trajectory(path: str | None, log: Any, trajectory: np.ndarray) -> None:
    """``--out``: ``ipc_timestamp x y theta``, one line a scan of ``log`` (nan where it has no
    pose), the benchmark's trajectory format."""
    if path is None:
        return
    rows = np.column_stack([log.stamps, trajectory])
    with atomic(path) as tmp:
        np.savetxt(tmp, rows, fmt="%.6f")


#: The refinements of the matcher's pose ``benchmark relations --method pairwise`` scores
#: beside it (:mod:`sensormodels.icp`).
REFINEMENTS = {"fitted_line_icp": point_to_fitted_line, "polyline_icp": point_to_polyline}


def _pairwise(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """The matcher and point-to-line ICP from the odometry guess on the local relations (up
    to ``--pairs`` of them, spread evenly), and the refinements from the matcher's pose (the
    matcher's pose kept where a scan has too few points on lines or segments: counted); how far
    the matcher and ICP are apart, pair by pair."""
    if log.poses is None:
        raise InvalidArgumentError(f"{log.source}: no odometry poses to guess from")
    i, j = key_to_scans(relations, log.stamps)
    ok = np.flatnonzero((i >= 0) & (j >= 0))
    guesses = relative(log.poses[i[ok]], log.poses[j[ok]])
    t_off, r_off = motion_errors(guesses, relations.motion[ok])
    local = np.flatnonzero((t_off < LOCAL[0]) & (r_off < LOCAL[1]))
    if args.pairs is not None:
        local, _ = spread(local, args.pairs)
    found: dict[str, list[np.ndarray]] = {k: [] for k in ("matcher", "icp", *REFINEMENTS)}
    unfitted = dict.fromkeys(REFINEMENTS, 0)
    seconds = 0.0
    for k in local:
        a, b = log.scan(int(i[ok[k]])), log.scan(int(j[ok[k]]))
        t = time.process_time()
        ours = match_scans(a, b, guesses[k], log.sensor_pose).pose
        seconds += time.process_time() - t
        found["matcher"].append(ours)
        found["icp"].append(point_to_line(a, b, guesses[k], log.sensor_pose))
        # From the matcher's pose: refinements, within its reach only.
        near = (within(a, MATCH_RANGE), within(b, MATCH_RANGE))
        for name, refine in REFINEMENTS.items():
            try:
                found[name].append(refine(*near, ours, log.sensor_pose))
            except InvalidArgumentError:
                found[name].append(ours)
                unfitted[name] += 1
    out: dict[str, Any] = {"relations": len(local)}
    for name, poses in found.items():
        t_err, r_err = motion_errors(np.array(poses), relations.motion[ok[local]])
        part = {"translation_error_m": summary(t_err), "rotation_error_rad": summary(r_err)}
        out |= part if name == "matcher" else {name: part}
    for name, count in unfitted.items():
        out[name]["unfitted"] = count
    # How far the two estimators are apart, pair by pair: where that is a fraction of their
    # error against the relations, the error is one they share, in the pairs or the relations.
    apart = motion_errors(np.array(found["matcher"]), np.array(found["icp"]))
    out["matcher_vs_icp"] = {"translation_m": summary(apart[0]), "rotation_rad": summary(apart[1])}
    return out | {"ms_per_scan": 1e3 * seconds / max(len(local), 1)}


def _laser_odometry(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """Laser odometry over the whole log (:func:`~sensormodels.matching.local_map_odometry`,
    ``--keyframes`` in its local map), scored by every relation."""
    start = time.process_time()
    trajectory = local_map_odometry(log, args.keyframes)
    seconds = time.process_time() - start
    _write_trajectory(args.out, log, trajectory)
    scored = score_relations(log, trajectory, relations)
    return scored | {"keyframes": args.keyframes, "ms_per_scan": 1e3 * seconds / max(len(log), 1)}


def _localize(args: argparse.Namespace, log: Any, relations: Any) -> dict[str, Any]:
    """The particle filter (``--params``, default the project's tracking settings) tracking
    every scan of the raw LOG on ``--map`` from the pose of ``--start-from``'s first scan (a
    corrected log keyed to LOG), scored by every relation."""
    from .evaluation.localization import track
    from .grid import OccupancyGrid
    from .io.amcl import read_amcl
    from .presets import TRACKING

    if args.map is None or args.start_from is None:
        raise InvalidArgumentError("--method localize: needs --map and --start-from")
    grid = OccupancyGrid.from_yaml(args.map)
    corrected = read_log(args.start_from)
    keys = key_to_raw(corrected, log)
    if corrected.poses is None or not (keys >= 0).any():
        raise InvalidArgumentError(f"--start-from: {args.start_from}: no pose of a scan of LOG")
    at = int(np.flatnonzero(keys >= 0)[0])
    # As localize reads a file: keys it leaves out are the project's tracking settings.
    settings = read_amcl(args.params or "sensormodels-defaults", log.range_max, base=TRACKING)
    start = time.process_time()
    start_pose = raw_robot_poses(corrected, log)[at]
    trajectory = track(log, grid, start_pose, int(keys[at]), settings)
    seconds = time.process_time() - start
    _write_trajectory(args.out, log, trajectory)
    scored = score_relations(log, trajectory, relations)
    return scored | {"first_scan": int(keys[at]), "ms_per_scan": 1e3 * seconds / len(log)}


def cmd_relations(args: argparse.Namespace) -> dict[str, Any]:
    if args.pairs is not None and args.pairs < 1:
        raise InvalidArgumentError(f"--pairs: {args.pairs}; expected an integer >= 1")
    if args.keyframes < 1:
        raise InvalidArgumentError(f"--keyframes: {args.keyframes}; expected an integer >= 1")
    log, relations = read_log_of(args), read_relations(args.relations)
    if args.out is not None and args.method == "pairwise":
        raise InvalidArgumentError("--out: pairwise scores matched pairs; it has no trajectory")
    methods = {
        "reference": _reference,
        "pairwise": _pairwise,
        "laser-odometry": _laser_odometry,
        "localize": _localize,
    }
    return {"method": args.method} | methods[args.method](args, log, relations)


def add_benchmark(sub: Any, run: Any) -> None:
    """The ``benchmark`` command."""
    bench = sub.add_parser("benchmark", help="scored against benchmark ground truth")
    actions = bench.add_subparsers(dest="action", required=True)
    p = actions.add_parser("relations", help="the SLAM benchmark's relation error")
    add_log_argument(p, "a raw benchmark log (or a corrected one, with --raw for reference)")
    p.add_argument("--relations", required=True, help="the benchmark's .relations file")
    p.add_argument(
        "--method",
        choices=("pairwise", "reference", "laser-odometry", "localize"),
        default="reference",
        help="reference: the log's poses; pairwise: the scan matcher and point-to-line ICP "
        "from the odometry guess on the local relations; laser-odometry: each scan matched "
        "to a local map of its last --keyframes keyframes, chained over the whole log; localize: "
        "the particle filter on --map from --start-from's first pose",
    )
    p.add_argument("--map", help="localize: the map_server MAP.yaml the filter runs on")
    p.add_argument(
        "--start-from", help="localize: a corrected log of LOG; the filter starts at its first pose"
    )
    p.add_argument(
        "--params", help="localize: the filter's settings (fit --out, amcl yaml, preset)"
    )
    p.add_argument(
        "--keyframes",
        type=int,
        default=KEYFRAMES[0],
        help=f"laser-odometry: keyframes in the local map (a scan is one {KEYFRAMES[1]} m or "
        f"{np.degrees(KEYFRAMES[2]):.0f} degrees from the last)",
    )
    p.add_argument("--raw", help="the raw log a corrected LOG is keyed to (reference)")
    p.add_argument("--pairs", type=int, help="pairwise: at most this many relations")
    p.add_argument(
        "--out",
        help="reference, laser-odometry, localize: write the trajectory (ipc_timestamp x y theta)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run(cmd_relations))
