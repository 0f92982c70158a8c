"""``sensormodels fleet fit LOGS... [--maps MAP ...] [--scheduler ADDRESS] [--json]``: the beam
model (or the likelihood field) learned from many logs at once, on a Dask cluster or here
(:mod:`sensormodels.fleet`)."""

from __future__ import annotations

import argparse
from typing import Any

from rich.console import Console
from rich.progress import Progress

from .errors import InvalidArgumentError
from .fleet import GROUPINGS, FleetFit

console = Console(stderr=True)


def _client(address: str | None) -> Any:
    """A Dask client of the scheduler at ``address`` (None: the fit runs in this process)."""
    if address is None:
        return None
    try:
        from dask.distributed import Client
    except ImportError:
        raise InvalidArgumentError(
            "--scheduler: needs Dask's distributed scheduler (pip install 'sensormodels[fleet]')"
        ) from None
    try:
        return Client(address, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InvalidArgumentError(
            f"--scheduler {address}: no Dask scheduler there ({exc})"
        ) from None


def _references(pairs: list[str]) -> dict[str, str]:
    """``RAW=CORRECTED`` pairs."""
    out = {}
    for pair in pairs:
        raw, sep, corrected = pair.partition("=")
        if not (sep and raw and corrected):
            raise InvalidArgumentError(f"--reference {pair}: expected RAW_LOG=CORRECTED_LOG")
        out[raw] = corrected
    return out


def _maps(logs: list[str], maps: list[str] | None) -> Any:
    if maps is None or len(maps) == 1:
        return None if maps is None else maps[0]
    if len(maps) != len(logs):
        raise InvalidArgumentError(
            f"--maps: {len(maps)} maps for {len(logs)} logs; expected 1 or {len(logs)}"
        )
    return maps


def _document(result: FleetFit, model: str) -> dict[str, Any]:
    groups = {}
    for name, fit in result.groups.items():
        params = {k: v for k, v in vars(fit.params).items() if k != "core"}
        groups[name] = {
            "params": params,
            "log_likelihood_per_beam": fit.log_likelihood_per_beam,
            # A fit that ends on a bound of its search is not called converged.
            "converged": fit.converged and not fit.at_bounds,
            "at_bounds": list(fit.at_bounds),
            "iterations": fit.iterations,
            "logs": result.logs[name],
            "readings": result.readings[name],
        }
    return {"model": model, "groups": groups, "failed": result.failed}


def cmd_fleet_fit(args: argparse.Namespace) -> dict[str, Any]:
    from . import fleet

    model = args.model.replace("-", "_")  # the command line's spelling, as fit's
    maps = _maps(args.logs, args.maps)
    references = _references(args.reference or [])
    client = _client(args.scheduler)
    try:
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("reading and casting the logs", total=None)

            def progress(group: str, iteration: int, ll: float) -> None:
                text = f"{group}: iteration {iteration}, log-likelihood per beam {ll:.4f}"
                bar.update(task, description=text)

            result = fleet.fit(
                args.logs,
                maps,
                client=client,
                group_by=args.group_by,
                model=model,
                references=references,
                on_error=args.on_error,
                checkpoint=args.checkpoint,
                progress=progress,
            )
    finally:
        if client is not None:
            client.close()
    return _document(result, model)


def add_fleet(sub: Any, run: Any) -> None:
    """The ``fleet`` command and its ``fit`` subcommand."""
    fleet = sub.add_parser("fleet", help="models learned from many logs, on Dask").add_subparsers(
        dest="action", required=True
    )
    fit = fleet.add_parser(
        "fit",
        help="learn the beam model (or the likelihood field) of each group of logs: the EM's "
        "sums map-reduced over a Dask cluster's workers, or here",
    )
    fit.add_argument("logs", nargs="+", help="logs (paths or fsspec URLs) with corrected poses")
    fit.add_argument(
        "--maps",
        nargs="+",
        help="map_server yamls: one for all logs or one a log (default: each log's own map, "
        "built from its scans at its poses)",
    )
    fit.add_argument(
        "--reference",
        action="append",
        metavar="RAW=CORRECTED",
        help="a raw log's corrected log: its scans take the corrected poses (repeatable)",
    )
    fit.add_argument(
        "--group-by",
        choices=GROUPINGS,
        default="log",
        help="one model a log (default), a map, or one for all",
    )
    fit.add_argument(
        "--model", choices=("beam", "likelihood-field"), default="beam", help="as fit's --model"
    )
    fit.add_argument("--scheduler", help="a Dask scheduler's address (default: run here)")
    fit.add_argument(
        "--on-error",
        choices=["fail", "skip"],
        default="fail",
        help="a log that cannot be read fails the fit (default) or is left out and reported",
    )
    fit.add_argument(
        "--checkpoint",
        help="a JSON file saved after every iteration; a fit started again with it goes on",
    )
    fit.add_argument("--json", action="store_true", help="print JSON")
    fit.set_defaults(func=run(cmd_fleet_fit))
