"""``sensormodels simulate sonar|laser`` and the sonar side of ``log info``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidArgumentError
from .grid import OccupancyGrid
from .io.amcl import read_amcl
from .io.sonar import read_scitos, read_sonar_bag, read_udacity8
from .models.beam import BeamParams
from .raycast import RayCaster
from .sonar.ring import SonarLog, SonarRing
from .sonar.simulator import RingSimulator

RINGS = {"pioneer3dx": SonarRing.pioneer3dx_front, "scitos": SonarRing.scitos_g5}


def _ring(args: argparse.Namespace) -> SonarRing:
    opening, max_range = np.radians(args.opening), args.max_range
    if args.ring in RINGS:
        preset = RINGS[args.ring]()
        return SonarRing(preset.mounts, opening, max_range, preset.min_range, preset.name)
    try:
        n = int(args.ring)
    except ValueError:
        raise InvalidArgumentError(
            f"ring: {args.ring!r}; expected a number of transducers or one of {sorted(RINGS)}"
        ) from None
    return SonarRing.uniform(n, opening=opening, max_range=max_range)


def _noise(spec: str | None, max_range: float) -> BeamParams | None:
    """The beam model's noise of a preset or file (its weights normalised), or None."""
    if spec is None:
        return None
    laser = read_amcl(spec, max_range, "beam").laser
    assert isinstance(laser, BeamParams)
    z_hit, z_short, z_max, z_rand = (float(v) for v in laser.weights)
    sigma, lam = laser.sigma_hit, laser.lambda_short
    return BeamParams(z_hit, z_short, z_max, z_rand, sigma, lam, max_range, normalize=True)


def cmd_simulate_sonar(args: argparse.Namespace) -> dict[str, Any]:
    grid = OccupancyGrid.from_yaml(args.map)
    ring = _ring(args)
    critical = None if args.critical_angle is None else np.radians(args.critical_angle)
    sim = RingSimulator(
        grid,
        ring,
        _noise(args.params, ring.max_range),
        critical_angle=critical,
        beyond=args.beyond,
        speed=args.speed,
    )
    schedule = args.schedule
    out = sim.simulate(np.array([args.pose]), schedule, rng=args.seed)
    return {
        "ring": ring.name,
        "transducers": len(ring),
        "schedule": schedule,
        "speed_m_s": sim.speed,
        "reading_time_s": sim.slot_time,
        "scan_time_s": sim.scan_time(schedule),
        "crosstalk_fraction": out.crosstalk_fraction,
        "readings": [float(v) for v in out.ranges[0]],
        "stamps": [float(v) for v in out.stamps[0]],
        "crosstalk": [bool(v) for v in out.crosstalk[0]],
    }


def cmd_simulate_laser(args: argparse.Namespace) -> dict[str, Any]:
    grid = OccupancyGrid.from_yaml(args.map)
    if args.beams < 1:
        raise InvalidArgumentError(f"beams: {args.beams}; expected at least 1")
    fov = np.radians(args.fov)
    angles = np.linspace(-fov / 2, fov / 2, args.beams)
    caster = RayCaster(grid, "exact", max_range=args.max_range)
    z_exp = caster.cast(np.array([args.pose]), angles)[0]
    noise = _noise(args.params, args.max_range)
    assert noise is not None
    z = noise.sample(z_exp, args.seed)
    return {
        "beams": args.beams,
        "angle_min": float(angles[0]),
        "angle_increment": float(angles[1] - angles[0]) if args.beams > 1 else 0.0,
        "range_max": args.max_range,
        "params": args.params,
        "ranges": [float(v) for v in z],
        "expected": [float(v) for v in z_exp],
    }


def add_simulate(sub: Any, run: Any) -> None:
    """``simulate sonar`` and ``simulate laser``; ``run(func)`` wraps a command's output."""
    simulate = sub.add_parser("simulate", help="simulated readings on a map").add_subparsers(
        dest="sensor", required=True
    )
    sonar = simulate.add_parser("sonar", help="one ring's readings, timing and crosstalk")
    _common(sonar, max_range=10.0)
    sonar.add_argument("--ring", default="24", help="transducers, or pioneer3dx / scitos")
    sonar.add_argument("--opening", type=float, default=15.0, help="cone, degrees")
    sonar.add_argument("--schedule", default="sequential", help="sequential or groups:K")
    sonar.add_argument("--critical-angle", type=float, help="specular walls, degrees")
    sonar.add_argument("--beyond", choices=("lost", "bounce"), default="lost")
    sonar.add_argument("--speed", type=float, help="speed of sound, m/s (default 20 C air)")
    sonar.add_argument("--params", help="beam noise: preset or amcl file (default none)")
    sonar.set_defaults(func=run(cmd_simulate_sonar))
    laser = simulate.add_parser("laser", help="one scan drawn from the beam model")
    _common(laser, max_range=30.0)
    laser.add_argument("--beams", type=int, default=181)
    laser.add_argument("--fov", type=float, default=180.0, help="field of view, degrees")
    laser.add_argument("--params", default="sensormodels-defaults", help="preset or amcl file")
    laser.set_defaults(func=run(cmd_simulate_laser))


def _common(p: argparse.ArgumentParser, max_range: float) -> None:
    p.add_argument("map", help="map_server yaml")
    p.add_argument("--pose", type=float, nargs=3, required=True, metavar=("X", "Y", "THETA"))
    p.add_argument("--max-range", type=float, default=max_range)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")


def read_sonar_log(path: Path, poses: str | None) -> SonarLog:
    """The sonar log at ``path`` by its kind: a ROSAria bag, the UCI ``.data`` ring, or the
    8-sonar text log (with ``poses``)."""
    if path.suffix == ".bag":
        return read_sonar_bag(path)
    if path.suffix in (".data", ".csv"):
        return read_scitos(path)
    if poses is None:
        raise InvalidArgumentError(f"{path}: an 8-sonar text log needs its pose file: --poses")
    return read_udacity8(path, poses)


def sonar_log_info(path: Path, poses: str | None) -> dict[str, Any]:
    log = read_sonar_log(path, poses)
    z = log.ranges
    return {
        "kind": "sonar",
        "ring": log.ring.name,
        "transducers": len(log.ring),
        "scans": len(log),
        "readings": int(z.size),
        "no_echo_share": round(log.no_echo_share(), 4),
        "median_reading_m": float(np.median(np.minimum(z, log.ring.max_range))),
        "max_range": log.ring.max_range,
        "opening_deg": float(np.degrees(log.ring.opening)),
        "poses": log.poses is not None,
        "duration_s": None if log.stamps is None else float(log.stamps[-1] - log.stamps[0]),
        "labels": sorted(set(log.labels)) if log.labels else None,
        "notes": list(log.notes),
    }
