"""``sensormodels landmarks eval plaza|mrclam PATH``: the landmark models on real logs."""

from __future__ import annotations

import argparse
from typing import Any


def cmd_landmarks_eval(args: argparse.Namespace) -> dict[str, Any]:
    # Evaluation is imported here, by the command only: the library never imports it.
    from .evaluation.landmarks import evaluate_mrclam, evaluate_plaza

    if args.dataset == "plaza":
        out = evaluate_plaza(args.path, seed=args.seed)
        out.pop("trajectories")
        return out
    return evaluate_mrclam(args.path)


def add_landmarks(sub: Any, run: Any) -> None:
    """The ``landmarks`` command and its ``eval`` subcommand."""
    landmarks = sub.add_parser("landmarks", help="landmark models on real logs").add_subparsers(
        dest="action", required=True
    )
    ev = landmarks.add_parser(
        "eval",
        help="plaza: range-only localization RMSE against ground truth, noise learned from the "
        "log; mrclam: range-bearing noise fitted without poses and its NIS",
    )
    ev.add_argument("dataset", choices=["plaza", "mrclam"])
    ev.add_argument("path", help="the Plaza .mat file (or its directory), the MRCLAM directory")
    ev.add_argument("--seed", type=int, default=0, help="the particle filter's seed (plaza)")
    ev.add_argument("--json", action="store_true", help="print JSON")
    ev.set_defaults(func=run(cmd_landmarks_eval))
