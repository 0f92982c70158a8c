"""``sensormodels tune``: a nav2 parameter file from a recording and its map, without
ground-truth poses (:mod:`sensormodels.tuning`)."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress

from .cli_args import add_log_argument, read_log_of
from .errors import InvalidArgumentError
from .grid import OccupancyGrid
from .io.amcl import AmclSettings, write_amcl
from .nav2 import ranking_set, translate
from .nav2.sharpness import choose_sharpness
from .scan import spread
from .tuning import Tuning, tune

console = Console(stderr=True)


def _nav2_names(laser: Any, motion: Any) -> dict[str, float]:
    """A learned model's numbers and the alphas under nav2's names."""
    keys = ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short")
    out = {k: float(getattr(laser, k)) for k in keys if hasattr(laser, k)}
    if hasattr(laser, "max_distance"):
        out["laser_likelihood_max_dist"] = float(laser.max_distance)
    return out | motion.document()


def _rounds(tuning: Tuning) -> list[dict[str, Any]]:
    return [
        {
            "params": _nav2_names(r.laser, r.motion),
            "held_out_log_likelihood_per_beam": r.held_out_log_likelihood_per_beam,
            "tracked_share": r.tracked_share,
        }
        for r in tuning.rounds
    ]


def cmd_tune(args: argparse.Namespace) -> dict[str, Any]:
    for name, value, least in (
        ("--rounds", args.rounds, 1),
        ("--blend-seeds", args.blend_seeds, 0),
    ):
        if value < least:
            raise InvalidArgumentError(f"{name}: {value}; expected an integer >= {least}")
    log, grid = read_log_of(args), OccupancyGrid.from_yaml(args.map)
    kind = "beam" if args.model == "beam" else "likelihood_field"
    nav2_kind = "beam" if kind == "beam" else args.nav2_model
    pose = None if args.initial_pose is None else np.asarray(args.initial_pose, float)
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("round 1: localizing", total=None)

        def progress(r: int, done: int, total: int) -> None:
            bar.update(task, description=f"round {r + 1}: localizing", completed=done, total=total)

        tuning = tune(log, grid, kind, pose, args.rounds, rng=args.seed, progress=progress)
        bar.update(task, description="translating into nav2's numbers")
        scans, _ = spread(np.flatnonzero(tuning.confident), 300)
        ranking = ranking_set(tuning.tracked, grid, scans, nav2_kind)
        translation = translate(tuning.laser, ranking, nav2_kind)
        alphas = tuning.motion.document()
        laser, sharpness = translation.laser, None
        if args.blend_seeds > 0:
            bar.update(task, description="following the recording in nav2 mode: the blend")
            sharpness = choose_sharpness(
                laser, alphas, tuning.tracked, grid, tuning.confident, args.blend_seeds, args.seed
            )
            laser, alphas = sharpness.laser, sharpness.alphas
    if args.out:
        settings = AmclSettings(tuning.laser, tuning.motion)
        write_amcl(args.out, settings, "ros1" if args.ros1 else "nav2", laser, alphas)
    return {
        "laser_model_type": nav2_kind,
        "params": laser.document() | alphas,
        "rounds": _rounds(tuning),
        "nav2": translation.document()
        | {"sharpness": None if sharpness is None else sharpness.document()},
        "steps": len(tuning.tracked),
    }


def add_tune(sub: Any, run: Any) -> None:
    """The ``tune`` command."""
    p = sub.add_parser(
        "tune",
        help="a nav2 amcl file learned from a bag and its map, without ground-truth poses",
    )
    add_log_argument(p, "a recording with scans and odometry (a ROS bag, or a CARMEN log)")
    p.add_argument("--map", required=True, help="the map_server MAP.yaml the robot runs on")
    p.add_argument("--model", choices=("beam", "likelihood-field"), default="likelihood-field")
    p.add_argument(
        "--nav2-model",
        choices=("likelihood_field_prob", "likelihood_field"),
        default="likelihood_field",
        help="nav2's model for a field fit (default likelihood_field, nav2's own: "
        "likelihood_field_prob tracks closer but finds the robot from fewer global starts)",
    )
    p.add_argument(
        "--initial-pose",
        type=float,
        nargs=3,
        metavar=("X", "Y", "YAW"),
        help="where the recording starts on the map (default: found by global localization)",
    )
    p.add_argument("--rounds", type=int, default=5, help="at most this many rounds")
    p.add_argument(
        "--blend-seeds",
        type=int,
        default=3,
        help="runs in nav2 mode along the recording for each blend of the learned file with "
        "nav2's defaults tried (sensormodels.nav2.sharpness: the flattest that tracks as well "
        "as the best); 0: the translated laser and learned alphas as they are",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="write the amcl parameter file here")
    p.add_argument("--ros1", action="store_true", help="write ROS 1 amcl's names")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run(cmd_tune))
