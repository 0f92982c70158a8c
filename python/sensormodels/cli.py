"""The ``sensormodels`` command line: demo, map build / info, log info, fit, score, match,
localize, simulate."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from .cli_args import add_log_argument, check_outputs, read_log_of, read_logs_of
from .cli_benchmark import add_benchmark
from .cli_features import add_features
from .cli_fleet import add_fleet
from .cli_landmarks import add_landmarks
from .cli_simulate import add_simulate, sonar_log_info
from .cli_tune import add_tune
from .errors import FileFormatError, InvalidArgumentError, SensorModelsError
from .evaluation.held_out import held_out_split
from .grid import OccupancyGrid
from .io.files import all_or_nothing
from .mapping import build_map
from .models.motion_velocity import VelocityMotionModel
from .scan import ScanLog, spread

console = Console(stderr=True)


def _log_info(log: ScanLog) -> dict[str, Any]:
    return _velocity_scale(log) | {
        "scans": len(log),
        "beams": log.beams,
        "angle_min": log.angle_min,
        "angle_increment": log.angle_increment,
        "range_max": log.range_max,
        "odometry": log.odometry_status(),
        "velocities": log.velocity_status(),
        "poses": log.pose_kind,
        "sensor_pose": [float(v) for v in log.sensor_pose],
        "skipped": log.skipped,
        "notes": list(log.notes),
    }


def _velocity_scale(log: ScanLog) -> dict[str, Any]:
    """The factors that bring the log's reported velocities to m/s and rad/s against its
    reference poses (:func:`~sensormodels.learning.fit_velocity_scale`), where it has both."""
    from .learning import fit_velocity_scale

    if log.velocity_status() == "absent" or log.pose_kind not in ("corrected", "tracked"):
        return {}
    try:
        return {"velocity_scale": list(fit_velocity_scale(log))}
    except InvalidArgumentError as exc:
        return {"velocity_scale": str(exc)}


def _map_info(grid: OccupancyGrid) -> dict[str, Any]:
    return {
        "width": grid.width,
        "height": grid.height,
        "resolution": grid.resolution,
        "origin": list(grid.origin),
        **grid.counts(),
    }


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float as None: JSON has no NaN or Infinity, and
    ``json.dumps`` would write them (a log whose readings are all NaN scores NaN)."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


def _print(info: dict[str, Any], as_json: bool, title: str) -> None:
    if as_json:
        print(json.dumps(strict_json(info), allow_nan=False))
        return
    table = Table(title=title, show_header=False)
    for key, value in info.items():
        table.add_row(key, str(value))
    Console().print(table)


def cmd_log_info(args: argparse.Namespace) -> int:
    path = Path(args.log)
    if args.poses is not None or path.suffix in (".data", ".csv", ".txt"):
        info = sonar_log_info(path, args.poses)
    else:
        try:
            info = _log_info(read_log_of(args))
        except FileFormatError as laser_error:
            if path.suffix != ".bag":
                raise
            try:  # a bag without LaserScan: a sonar ring's PointCloud?
                info = sonar_log_info(path, None)
            except FileFormatError:
                raise laser_error from None
    _print(info, args.json, str(args.log))
    return 0


def _run(func: Any) -> Any:
    """A command that returns its output as a dict, printed as a table or JSON."""

    def command(args: argparse.Namespace) -> int:
        _print(func(args), args.json, f"{args.command} {getattr(args, 'sensor', '')}".strip())
        return 0

    return command


def cmd_map_info(args: argparse.Namespace) -> int:
    _print(_map_info(OccupancyGrid.from_yaml(args.map)), args.json, str(args.map))
    return 0


def cmd_map_build(args: argparse.Namespace) -> int:
    log = read_log_of(args)
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("mapping", total=len(log))
        result = build_map(
            log,
            args.resolution,
            clear_range=args.clear_range,
            progress=lambda done, total: bar.update(task, completed=done),
        )
    path = result.grid.to_yaml(args.out)
    console.print(
        f"wrote {path} ({result.grid.width} x {result.grid.height} cells): "
        f"{result.hits} hits, {result.cleared} clearing beams, {result.skipped} skipped"
    )
    return 0


def _fit(
    logs: list[ScanLog],
    grids: list[OccupancyGrid],
    scans: list[np.ndarray | None],
    model: str,
    stage: Any = lambda text: None,
    sigma_law: str = "constant",
) -> tuple[Any, dict[str, Any], Any]:
    """The fit of ``model`` (nav2's spelling) to ``scans`` (None: every scan) of each log on its
    grid, pooled where there are several (each log at its laser's max range), the beam model's
    sigma_hit by ``sigma_law``; the counts to report, and the beam model's readings with their
    z* (one log's; None for the field or a pool). ``stage(text)`` is told what runs next (the
    progress display)."""
    from .learning import (
        beam_data,
        end_point_distances,
        end_point_ranges,
        select_beam_model,
        select_field_law,
    )
    from .models import BeamParams, LikelihoodFieldParams
    from .models.beam import fit_beam_em

    stage("end-point distances")
    distances = [end_point_distances(*x) for x in zip(logs, grids, scans, strict=True)]
    for log, grid, d in zip(logs, grids, distances, strict=True):
        _check_on_map(log, grid, d)
    if model == "beam":
        stage("ray casting z*")
        datas = [beam_data(*x) for x in zip(logs, grids, scans, strict=True)]
        stage(f"EM on {sum(len(d) for d in datas)} beams")
        extra: dict[str, Any] = {}
        if sigma_law == "auto":
            chosen = select_beam_model(logs[0], grids[0], scans[0], ("constant", "linear"))
            sigma_law, extra["sigma_law_scores"] = chosen.name, chosen.scores
        if len(datas) == 1:
            beam = BeamParams.fit(
                datas[0].z, datas[0].z_exp, datas[0].max_range, sigma_law=sigma_law
            )
        else:
            zs, es = [d.z for d in datas], [d.z_exp for d in datas]
            beam = fit_beam_em(zs, es, [d.max_range for d in datas], sigma_law=sigma_law)
        # The logs' skipped beams by kind, zero counts kept (as one log's).
        kinds = dict.fromkeys(k for d in datas for k in d.skipped)
        skipped = {k: sum(d.skipped.get(k, 0) for d in datas) for k in kinds}
        extra |= {"sigma_law": sigma_law, "beams": sum(len(d) for d in datas), "skipped": skipped}
        return beam, extra, datas[0] if len(datas) == 1 else None
    d = np.concatenate(distances)
    stage(f"EM on {d.size} end points")
    found: dict[str, Any] = {}
    if sigma_law == "auto":
        sigma_law, found["sigma_law_scores"] = select_field_law(logs[0], grids[0], scans[0])
    z = None  # the readings only the range law learns from
    if sigma_law == "linear":
        z = np.concatenate([end_point_ranges(x, s) for x, s in zip(logs, scans, strict=True)])
    floor = min(g.resolution for g in grids) / 2
    top = max(x.range_max for x in logs)
    field = LikelihoodFieldParams.fit(d, top, ranges=z, sigma_law=sigma_law, min_sigma=floor)
    return field, found | {"sigma_law": sigma_law, "beams": int(d.size)}, None


#: A log lies in a map where at least this share of its end points is within 0.5 m of a wall:
#: on its own map a log has about 95 %; a log fitted against another map exited 0 with a
#: sigma_hit of 3.8 m.
ON_MAP_SHARE = 0.25


def _check_on_map(log: ScanLog, grid: OccupancyGrid, distances: np.ndarray) -> None:
    """Refuse to fit ``log`` on ``grid`` where its poses do not put its scans on the map."""
    share = float((distances < 0.5).mean()) if distances.size else 0.0
    if share < ON_MAP_SHARE:
        raise InvalidArgumentError(
            f"{log.source}: {share:.0%} of the end points lie within 0.5 m of a wall of the map "
            f"(expected at least {ON_MAP_SHARE:.0%}); is the map this log's, in its frame?"
        )


def _learned_motion(log: ScanLog, info: dict[str, Any]) -> Any:
    """The odometry's noise learned from ``log`` (None without odometry, or where it cannot be
    learned: ``info["motion"]`` says why), reported in ``info["motion"]``."""
    from .learning import fit_motion

    if log.odometry_end is None:
        return None
    if log.odometry_status() == "absent":
        info["motion"] = {"not_learned": "the odometry is absent (it never moves)"}
        return None
    try:
        motion, counts = fit_motion(log)
    except InvalidArgumentError as exc:
        info["motion"] = {"not_learned": str(exc)}
        return None
    alphas = motion.params.document()
    info["motion"] = alphas | counts | {"at_bounds": list(motion.at_bounds)}
    return motion.params


def _nav2_translation(log: ScanLog, grid: OccupancyGrid, learned: Any, kind: str) -> Any:
    """The learned laser model translated into nav2's numbers (model ``kind`` for a field fit),
    on up to 300 of the log's scans spread evenly, against 20 poses perturbed around each."""
    from .nav2 import ranking_set, translate

    scans, _ = spread(np.arange(len(log)), 300)
    return translate(learned, ranking_set(log, grid, scans, kind), kind)


def cmd_fit(args: argparse.Namespace) -> int:
    from .io.amcl import model_type, settings_for, write_amcl

    kind = str(model_type(args.model))
    pooled = len(args.log) > 1
    if pooled and (args.nav2 or args.ros1 or args.plot or args.sigma_law == "auto"):
        option = "--nav2" if args.nav2 else "--ros1" if args.ros1 else "--plot"
        option = "--sigma-law auto" if args.sigma_law == "auto" else option
        raise InvalidArgumentError(f"{option}: of one log's fit (this fit pools {len(args.log)})")
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"reading {', '.join(args.log)}", total=None)
        logs = read_logs_of(args)
        maps = _maps_of(args.map or [], args.held_out, logs)
        fit_scans = [None if not args.held_out else held_out_split(len(x))[1] for x in logs]
        stage = lambda t: bar.update(task, description=t)  # noqa: E731
        grids = [m.grid for m in maps]
        result, extra, data = _fit(logs, grids, fit_scans, kind, stage, args.sigma_law)
        translation = None
        if args.nav2 or args.ros1:
            bar.update(task, description="translating the fit into nav2's numbers")
            nav2_kind = "beam" if kind == "beam" else args.nav2_model
            translation = _nav2_translation(logs[0], maps[0].grid, result.params, nav2_kind)
        held = _held_out_scores(result.params, logs, maps) if args.held_out else None
    params = {k: v for k, v in vars(result.params).items() if k != "core"}
    info = {
        "laser_model_type": kind,
        "params": params,
        "held_out": bool(args.held_out),
        "log_likelihood_per_beam": result.log_likelihood_per_beam,
        # A fit that ends on a bound of its search is not called converged.
        "converged": result.converged and not result.at_bounds,
        "at_bounds": list(result.at_bounds),
        "iterations": result.iterations,
        **extra,
    }
    if held is not None:
        info |= {"held_out_log_likelihood_per_beam": held, "maps": [m.where for m in maps]}
    if pooled:
        info["logs"] = list(args.log)
    # The filter's other settings as localize uses them with no file, the motion noise learned
    # where the log has odometry (one log's: a pool learns the laser only).
    settings = settings_for(result.params)
    motion = None if pooled else _learned_motion(logs[0], info)
    if motion is not None:
        settings = dataclasses.replace(settings, motion=motion)
    if translation is not None:
        info["nav2"] = translation.document()
    for path, style in ((args.out, "flat"), (args.nav2, "nav2"), (args.ros1, "ros1")):
        if path:
            write_amcl(path, settings, style, None if translation is None else translation.laser)
    if args.plot:
        if data is None:
            raise SensorModelsError("--plot: the fit pictures are of the beam model")
        from .plot import save_fit_pictures

        save_fit_pictures(result.params, data.z, data.z_exp, result, args.plot)
    _print(info, args.json, f"{kind} model fit: {', '.join(args.log)}")
    return 0


@dataclass(frozen=True)
class _Map:
    """A log's map: given (``--map``), or built from its even scans for a held-out fit."""

    grid: OccupancyGrid
    where: str


def _maps_of(given: list[str], held_out: bool, logs: list[ScanLog]) -> list[_Map]:
    """One map a log: the ``--map`` ``given`` for all or for each; ``held_out`` and none
    given, each built from its log's even scans (the held-out protocol's)."""
    if len(given) not in (0, 1, len(logs)):
        raise InvalidArgumentError(
            f"--map: {len(given)} maps for {len(logs)} logs; expected 1 or {len(logs)}"
        )
    if not given and not held_out:
        raise InvalidArgumentError("--map: required (without --held-out, the log's map)")
    if not given:
        built = [build_map(x.select(held_out_split(len(x))[0]), 0.05).grid for x in logs]
        return [_Map(g, "built from the even scans") for g in built]
    paths = given * len(logs) if len(given) == 1 else given
    return [_Map(OccupancyGrid.from_yaml(p), p) for p in paths]


def _held_out_scores(laser: Any, logs: list[ScanLog], maps: list[_Map]) -> float:
    """The mean log-likelihood per beam of ``laser`` on the logs' held-out scans (3 mod 4), at
    their reference poses, each log at its laser's max range."""
    from .learning import require_poses

    total = beams = 0.0
    for log, m in zip(logs, maps, strict=True):
        at = dataclasses.replace(laser, max_range=log.range_max)
        scans = held_out_split(len(log))[2]
        per, n, _ = _score_laser(at, log, m.grid, require_poses(log), scans)
        total, beams = total + per * n, beams + n
    return total / max(beams, 1)


def cmd_score(args: argparse.Namespace) -> int:
    from .learning import require_poses

    log = read_log_of(args)
    poses = require_poses(log)
    # Held out: the protocol's scored scans (3 mod 4), on its map unless the user gives one.
    scans = held_out_split(len(log))[2] if args.held_out else np.arange(len(log))
    (m,) = _maps_of([args.map] if args.map else [], args.held_out, [log])
    scores = [_score(log, m.grid, poses, scans, params, args.model) for params in args.params]
    info = {
        "held_out": bool(args.held_out),
        "map": "given" if args.map else m.where,
        "scans": "3 mod 4 (held out)" if args.held_out else "all",
        "beams": scores[0]["beams"],
        "scores": scores,
    }
    _print(info, args.json, f"score: {args.log}")
    return 0


def _score(
    log: ScanLog,
    grid: OccupancyGrid,
    poses: np.ndarray,
    scans: np.ndarray,
    params: str,
    model: str | None,
) -> dict[str, Any]:
    """The score of the parameter file (or preset) ``params``: see :func:`_score_laser`."""
    from .io.amcl import read_amcl
    from .presets import NAMED

    # A preset holds both models: score scores the beam model unless told otherwise.
    settings = read_amcl(params, log.range_max, model or ("beam" if params in NAMED else None))
    per_beam, beams, skipped = _score_laser(settings.laser, log, grid, poses, scans, params)
    return {
        "params": params,
        "laser_model_type": settings.laser_model_type,
        "log_likelihood_per_beam": per_beam,
        "beams": beams,
        "skipped": skipped,
        "notes": list(settings.notes),
    }


def _score_laser(
    laser: Any,
    log: ScanLog,
    grid: OccupancyGrid,
    poses: np.ndarray,
    scans: np.ndarray,
    name: str = "the fit",
) -> tuple[float, int, dict[str, int]]:
    """The mean log-likelihood per beam of ``scans`` at their reference poses under ``laser``
    (z* by exact ray casting for the beam model), the beams scored and those skipped."""
    sensor = laser.bind(grid, caster="exact")
    total, counts = 0.0, Counter[str]()
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"scoring {name}", total=len(scans))
        for k in scans:
            total += float(sensor.log_likelihood(log.scan(int(k)), poses[k][None])[0])
            counts.update(sensor.counts(log.scan(int(k))))
            bar.update(task, advance=1)
    beams = counts.pop("scored", 0)
    return total / max(beams, 1), beams, {k: v for k, v in counts.items() if v}


def cmd_match(args: argparse.Namespace) -> int:
    from .evaluation.matching import (
        evaluate_odometry,
        evaluate_scan_to_map,
        evaluate_scan_to_scan,
    )

    if args.scans is not None and args.scans < 1:
        raise InvalidArgumentError(f"--scans: {args.scans}; expected an integer >= 1")
    log = read_log_of(args)
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"matching ({args.mode})", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        if args.mode == "scan-to-map":
            if not args.map:
                raise SensorModelsError("--map: scan-to-map needs the map_server MAP.yaml")
            try:
                perturb = tuple(float(v) for v in args.perturb.split(","))
            except ValueError:
                perturb = ()
            if len(perturb) != 2:
                raise SensorModelsError(f"--perturb: {args.perturb!r}; expected METRES,RADIANS")
            info = evaluate_scan_to_map(
                log,
                OccupancyGrid.from_yaml(args.map),
                (perturb[0], perturb[1]),
                scans=args.scans,
                rng=args.seed,
                progress=progress,
            )
        else:
            info = evaluate_scan_to_scan(log, pairs=args.scans, progress=progress)
            if args.odometry:
                info["odometry"] = evaluate_odometry(log, progress=progress)
    _print(info, args.json, f"scan matching ({args.mode}): {args.log}")
    return 0


def _motion_source(log: ScanLog, motion: str, scale: list[float] | None = None) -> ScanLog:
    """``log`` with the motion source ``localize`` was asked for: its odometry, refused where
    it is absent (it never moves: the filter would not follow the robot), laser odometry, or
    its velocities times ``scale``."""
    if scale is not None and motion != "velocity":
        raise InvalidArgumentError("--velocity-scale: of --motion velocity")
    if scale is not None and not all(np.isfinite(k) and k != 0 for k in scale):
        raise InvalidArgumentError(f"--velocity-scale: {scale}; expected two finite factors, not 0")
    if motion == "velocity":
        if log.velocity_status() == "absent":
            raise InvalidArgumentError(f"{log.source}: it reports no velocities (none, or zeros)")
        assert log.velocities is not None
        return dataclasses.replace(log, velocities=log.velocities * np.asarray(scale or [1, 1]))
    if motion == "laser":
        from .matching import with_laser_odometry

        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("laser odometry", total=len(log))
            return with_laser_odometry(log, lambda done, total: bar.update(task, completed=done))
    if log.odometry_status() == "absent":
        raise InvalidArgumentError(
            f"{log.source}: its odometry is absent (none, or it never moves while the robot "
            "drives); --motion laser localizes with scan matching's motions instead"
        )
    return log


def _localize_settings(args: argparse.Namespace, max_range: float) -> tuple[Any, int, Any, Any]:
    """The filter's settings, particle count, KLD sampling and annealing for ``localize``.
    Keys a file leaves out are the project's tracking settings (sensormodels-defaults), and for
    a global start its global-start settings (docs/localization.md)."""
    from . import presets
    from .io.amcl import read_amcl, settings_for
    from .localization import KLDSampling

    glob = presets.GLOBAL_START if args.global_start else {}
    if args.params is None:
        laser = read_amcl("sensormodels-defaults", max_range, args.model).laser
        settings = settings_for(laser, glob)
    else:
        settings = read_amcl(args.params, max_range, args.model, base=presets.TRACKING | glob)
    particles = args.particles if args.particles is not None else (10_000 if glob else 5_000)
    kld = KLDSampling(**presets.GLOBAL_KLD) if glob else (KLDSampling() if args.kld else None)
    min_ess = args.min_ess if args.min_ess is not None else (0.3 if glob else None)
    return settings, particles, kld, min_ess


def cmd_localize(args: argparse.Namespace) -> int:
    from .evaluation.localization import run_localization
    from .learning import require_poses
    from .localization import Relocalization

    if args.gif_every < 1:
        raise SensorModelsError(f"--gif-every: {args.gif_every}; expected at least 1 scan")
    log = read_log_of(args)
    reference = require_poses(log)  # what it is scored against, before any work
    log = _motion_source(log, args.motion, args.velocity_scale)
    settings, particles, kld, min_ess = _localize_settings(args, log.range_max)
    grid = OccupancyGrid.from_yaml(args.map)
    frames: list[Any] = []

    def record(k: int, mcl: Any, estimate: np.ndarray) -> None:
        if args.gif and k % args.gif_every == 0:
            shown = mcl.particles[:: max(len(mcl.particles) // 2000, 1)]
            frames.append((k, shown.copy(), estimate, reference[k]))

    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("localizing", total=len(log))
        info, estimates = run_localization(
            log,
            grid,
            settings,
            particles,
            args.global_start,
            args.seed,
            progress=lambda done, total: bar.update(task, completed=done),
            refine=not args.no_refine,
            kld=kld,
            on_step=record,
            min_ess=min_ess,
            relocalize=None if args.relocalize is None else Relocalization(args.relocalize),
            velocity=VelocityMotionModel() if args.motion == "velocity" else None,
        )
    if args.plot:
        from .plot import save_localization_picture

        save_localization_picture(
            grid, args.plot, reference, estimates, info["relocalized_at_scan"]
        )
    if args.gif:
        from .plot import save_particle_gif

        save_particle_gif(grid, args.gif, frames)
    if not args.timing:  # the same input and seed print the same bytes
        info.pop("ms_per_update", None)
    info = {"laser_model_type": settings.laser_model_type, **info, "notes": list(settings.notes)}
    _print(info, args.json, f"localization: {args.log}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(out=Path(args.out), data=Path(args.data) if args.data else None)


def _add_demo_and_map(sub: Any) -> None:
    """``demo``, ``map build`` and ``map info``."""
    demo = sub.add_parser("demo", help="run the whole chain on the embedded real data")
    demo.add_argument("--out", default="sensormodels-demo", help="output directory")
    demo.add_argument("--data", default=None, help="data directory (default: the repo's data/)")
    demo.set_defaults(func=cmd_demo)

    map_cmd = sub.add_parser("map", help="occupancy grid maps").add_subparsers(
        dest="action", required=True
    )
    build = map_cmd.add_parser("build", help="map a log with known (corrected) poses")
    add_log_argument(build)
    build.add_argument("--resolution", type=float, default=0.05, help="cell side, m")
    build.add_argument(
        "--clear-range", type=float, default=None, help="no-return clearing range, m"
    )
    build.add_argument("--out", required=True, help="output MAP.yaml")
    build.set_defaults(func=cmd_map_build)
    info = map_cmd.add_parser("info", help="size and cell counts of a map_server map")
    info.add_argument("map")
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=cmd_map_info)


def _add_fit(sub: Any) -> None:
    """``fit``."""
    fit = sub.add_parser(
        "fit",
        help="learn a laser model ([PR] Tables 6.2, 6.3) from a log and a map (in-sample, or "
        "held out), pooled over several logs",
    )
    add_log_argument(fit, many=True)
    fit.add_argument(
        "--map",
        action="append",
        help="map_server MAP.yaml of the log's environment: one for all logs or one a log "
        "(required but with --held-out, which builds each log's from its even scans)",
    )
    fit.add_argument(
        "--held-out",
        action="store_true",
        help="the held-out protocol: learn on scans 1 mod 4 and score on scans 3 mod 4, the map "
        "from the even scans unless given",
    )
    fit.add_argument("--json", action="store_true")
    fit.add_argument("--model", choices=("beam", "likelihood-field"), default="beam")
    fit.add_argument(
        "--sigma-law",
        choices=("constant", "linear", "auto"),
        default="constant",
        help="sigma_hit: constant ([PR]), linear in the range (sigma_hit + sigma_hit_slope z*, "
        "the field's in the reading z), or auto: the one that scores higher on every other fit "
        "scan when learned on the rest (one log)",
    )
    fit.add_argument("--out", help="write the parameters (this project's yaml, full precision)")
    fit.add_argument("--nav2", help="write a nav2_amcl parameters file (with laser_model_type)")
    fit.add_argument("--ros1", help="write a ROS 1 amcl parameters file (laser_*, odom_* names)")
    fit.add_argument(
        "--nav2-model",
        choices=("likelihood_field_prob", "likelihood_field"),
        default="likelihood_field_prob",
        help="nav2's model for a field fit in the nav2 / ROS 1 file (default "
        "likelihood_field_prob, the one that multiplies the beams as [PR] Table 6.3)",
    )
    fit.add_argument(
        "--plot", help="write the histograms at z* = 3 m and 4 m with the fit, and the EM trace"
    )
    fit.set_defaults(func=cmd_fit)


def _add_score(sub: Any) -> None:
    """``score``."""
    score = sub.add_parser(
        "score", help="mean log-likelihood per beam of a log under a laser model's parameters"
    )
    add_log_argument(score)
    score.add_argument(
        "--map",
        help="map_server MAP.yaml of the log's environment (required but with --held-out, "
        "which builds it from the log's even scans when not given)",
    )
    score.add_argument(
        "--params",
        required=True,
        nargs="+",
        help="params.yaml files (from fit --out), nav2_amcl yamls or presets (nav2-defaults, "
        "ros1-defaults, ...): each scored, side by side",
    )
    score.add_argument(
        "--held-out",
        action="store_true",
        help="score only the held-out protocol's scans (3 mod 4: neither fitted on by a "
        "held-out fit, on scans 1 mod 4, nor mapped, from the even scans)",
    )
    score.add_argument(
        "--model",
        choices=("beam", "likelihood-field"),
        help="the model to score (default: the file's laser_model_type; a preset's is beam)",
    )
    score.add_argument("--json", action="store_true")
    score.set_defaults(func=cmd_score)


def _add_match(sub: Any) -> None:
    """``match``."""
    match = sub.add_parser("match", help="scan matching on the likelihood field, scored")
    add_log_argument(match)
    match.add_argument("--map", help="map_server MAP.yaml (scan-to-map)")
    match.add_argument("--mode", choices=("scan-to-scan", "scan-to-map"), default="scan-to-scan")
    match.add_argument("--perturb", default="0.3,0.17", help="scan-to-map start offset: m,rad")
    match.add_argument("--scans", type=int, default=None, help="evenly spread scans (or pairs)")
    match.add_argument("--seed", type=int, default=0)
    match.add_argument(
        "--odometry", action="store_true", help="also laser odometry over the log (slow)"
    )
    match.add_argument("--json", action="store_true")
    match.set_defaults(func=cmd_match)


def _add_motion_source(loc: Any) -> None:
    """``localize``'s motion source."""
    loc.add_argument(
        "--motion",
        choices=("odometry", "laser", "velocity"),
        default="odometry",
        help="the motion source: the log's odometry, laser odometry (scan-to-scan matching; "
        "for a log whose odometry is absent), or the velocities it reports ([PR] Table 5.3's "
        "velocity motion model, its default noise)",
    )
    loc.add_argument(
        "--velocity-scale",
        nargs=2,
        type=float,
        metavar=("K_V", "K_W"),
        help="with --motion velocity: factors bringing the reported v and w to m/s and rad/s "
        "(log info reports them against a corrected log's poses)",
    )


def _add_localize(sub: Any) -> None:
    """``localize``."""
    loc = sub.add_parser("localize", help="Monte Carlo localization along a log, scored")
    add_log_argument(loc)
    loc.add_argument("--map", required=True, help="map_server MAP.yaml")
    loc.add_argument(
        "--model",
        choices=("likelihood-field", "beam"),
        help="the laser model (default: the file's laser_model_type, else likelihood-field)",
    )
    loc.add_argument(
        "--params",
        help="settings file (fit --out, a nav2 or ROS 1 amcl yaml: its laser_model_type is "
        "used) or a preset: nav2-defaults, ros1-defaults, sensormodels-defaults",
    )
    loc.add_argument("--particles", type=int, help="default 5,000; a global start 10,000")
    _add_motion_source(loc)
    loc.add_argument(
        "--global",
        dest="global_start",
        action="store_true",
        help="global start, with the global-start settings where not given (presets."
        "GLOBAL_START's odometry noise, beams and tempering, --min-ess 0.3, KLD sampling from "
        "3,000 particles)",
    )
    loc.add_argument("--seed", type=int, default=0)
    loc.add_argument("--json", action="store_true")
    loc.add_argument("--timing", action="store_true", help="report ms_per_update (wall time)")
    loc.add_argument("--plot", help="write the estimated trajectory over the map (PNG)")
    loc.add_argument("--gif", help="write an animation of the particle cloud (GIF)")
    loc.add_argument("--gif-every", type=int, default=5, help="scans between GIF frames")
    loc.add_argument(
        "--kld",
        action="store_true",
        help="KLD-adaptive particle count from nav2's 500 (a global start: always, from 3,000)",
    )
    loc.add_argument(
        "--min-ess",
        type=float,
        help="anneal updates to keep this fraction of the particles effective (default: none; "
        "a global start 0.3)",
    )
    loc.add_argument(
        "--relocalize",
        type=float,
        metavar="NATS",
        help="redraw half the particles where the median fit of 10 scans (best particle's "
        "log-likelihood per beam) falls below this",
    )
    loc.add_argument(
        "--no-refine", action="store_true", help="report the particles' mean unrefined"
    )
    loc.set_defaults(func=cmd_localize)


def _add_log(sub: Any) -> None:
    """``log info``."""
    log_cmd = sub.add_parser("log", help="laser and sonar logs").add_subparsers(
        dest="action", required=True
    )
    log_info = log_cmd.add_parser("info", help="scans, beams and geometry of a log")
    add_log_argument(log_info)
    log_info.add_argument("--poses", help="the pose file of an 8-sonar text log")
    log_info.add_argument("--json", action="store_true")
    log_info.set_defaults(func=cmd_log_info)


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``sensormodels``."""
    p = argparse.ArgumentParser(prog="sensormodels", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    for add in (_add_demo_and_map, _add_fit, _add_score, _add_match, _add_localize, _add_log):
        add(sub)
    add_simulate(sub, _run)
    add_landmarks(sub, _run)
    add_features(sub, _run)
    add_tune(sub, _run)
    add_benchmark(sub, _run)
    add_fleet(sub, _run)
    return p


#: Exit statuses: a usage error (a bad option or value, as argparse's own) and a data error (a
#: file that is missing, unreadable or malformed).
USAGE_ERROR, DATA_ERROR, INTERRUPTED = 2, 3, 130


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; errors are printed as one line naming what was wrong: exit status 2 for a
    usage error, 3 for a file that cannot be read as what it should be, 130 for Ctrl-C."""
    args = parser().parse_args(argv)
    try:
        check_outputs(args)
        with all_or_nothing():
            return int(args.func(args))
    except (SensorModelsError, OSError) as exc:
        # Plain print: one unwrapped line that scripts can grep.
        print(f"error: {exc}", file=sys.stderr)
        data = isinstance(exc, FileFormatError | OSError)
        return DATA_ERROR if data else USAGE_ERROR
    except KeyboardInterrupt:
        # The outputs were rolled back; the shell's status for a process ended by SIGINT.
        print("interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
