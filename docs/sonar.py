"""Sonar on real logs and "will it work for ultrasound?": writes ``docs/sonar.md``.

Run from the repository root: ``python docs/sonar.py [--seeds N] [--part pioneer|scitos|
ultrasound]`` (``--report-only`` rewrites the .md from ``docs/sonar.json``). Three parts:

- Pioneer 3-DX corridor (``../shared/data/sonar``): an occupancy grid from the 8 front sonars and
  the odometry ([PR] Table 9.2's cone), and the sonar beam model fitted by EM on the same readings
  and map (in-sample: there is no other map of that corridor), with and without specular walls;
- SCITOS G5 24-ring (UCI wall-following data): its real share of no-echo readings and of isolated
  short readings, next to the ring simulator's in a room, each schedule;
- the ultrasound question: a simulated 24-ring (15 deg, 5 m) driven along the corrected Intel and
  FR079 trajectories on their maps (from the even scans), the particle filter from a global start
  on the raw odometry with (a) the sonar beam model on the cone and (b) the likelihood field on
  the end point of the cone's axis, in an ideal world (every surface echoes, one transducer at a
  time) and with specular walls and crosstalk (30-degree critical angle, one mirror bounce, six
  transducers fired at once).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm
from sensormodels import plot
from sensormodels.evaluation.held_out import held_out_split
from sensormodels.evaluation.localization import score_trajectory
from sensormodels.io.amcl import settings_for
from sensormodels.io.log import read_log
from sensormodels.io.sonar import read_scitos, read_sonar_bag
from sensormodels.localization import KLDSampling, MonteCarloLocalization
from sensormodels.mapping import build_map
from sensormodels.models.sonar_beam import readings_and_cone
from sensormodels.presets import GLOBAL_KLD, GLOBAL_START
from sensormodels.sonar.mapping import build_sonar_map

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, LOGS, ROOT, SHARED, machine

SONAR_DATA = SHARED / "sonar"
#: The simulated ring's range: 5 m, the Pioneer's and the SCITOS's (the lecture's 10 m makes the
#: specular cone's table 2.4 times as slow to build: a lost ping searches its whole sector).
RANGE = 5.0
#: Per-log filter settings, as docs/localization.py: FR079's odometry never reports reversing
#: (its translation noise is twice the step, alpha3 = 4, to take the robot backwards too).
PER_LOG = {"Intel": {}, "FR079": {"alpha3": 4.0}}
CRITICAL = np.radians(30.0)
#: The simulated transducers' noise: 3 cm, a few short and random readings (the Pioneer fit's
#: z_short and z_rand are near these).
NOISE = {"z_hit": 0.85, "z_short": 0.07, "z_max": 0.02, "z_rand": 0.06, "sigma_hit": 0.03}
WORLDS = {
    "ideal": {"critical_angle": None, "beyond": "lost", "schedule": "sequential"},
    "specular + crosstalk": {
        "critical_angle": CRITICAL,
        "beyond": "bounce",
        "schedule": "groups:6",
    },
}


def mixture(max_range: float, lambda_short: float = 0.5) -> sm.BeamParams:
    return sm.BeamParams(**NOISE, lambda_short=lambda_short, max_range=max_range, normalize=True)


# --- Pioneer ------------------------------------------------------------------------------------


def pioneer() -> dict[str, Any]:
    log = read_sonar_bag(SONAR_DATA / "pioneer3dx_corridor_sonar.bag")
    built = build_sonar_map(log)
    grid = built.grid
    fits = {}
    for label, opening, critical, beyond in [
        ("axis ray (0.5 deg)", np.radians(0.5), None, "lost"),
        ("cone 15 deg", log.ring.opening, None, "lost"),
        ("cone 15 deg, specular 30 deg, lost", log.ring.opening, CRITICAL, "lost"),
        ("cone 15 deg, specular 30 deg, bounce", log.ring.opening, CRITICAL, "bounce"),
    ]:
        fit = sm.SonarBeamParams.fit(
            log.scans(), log.poses, grid, opening=opening, critical_angle=critical, beyond=beyond
        )
        m = fit.params.mixture
        fits[label] = {
            "z_hit": m.z_hit,
            "z_short": m.z_short,
            "z_max": m.z_max,
            "z_rand": m.z_rand,
            "sigma_hit": m.sigma_hit,
            "lambda_short": m.lambda_short,
            "log_likelihood_per_reading": fit.log_likelihood_per_beam,
            **residual_shares(log, grid, opening),
        }
    picture(grid, log)
    return {
        "scans": len(log),
        "readings": int(log.ranges.size),
        "no_echo_share": log.no_echo_share(),
        "map": {"hits": built.hits, "cleared": built.cleared, "cells": list(grid.state.shape)},
        "notes": list(log.notes),
        "fits": fits,
    }


def residual_shares(log, grid, opening) -> dict[str, float]:
    """How the echoed readings sit against the map's z* (plain cone of ``opening``)."""
    cone = sm.SonarCone(grid, opening, log.ring.max_range)
    z, z_exp = readings_and_cone(log.scans(), log.poses, cone)
    d = (z - z_exp)[np.isfinite(z)]
    return {
        "within_0.2m": float(np.mean(np.abs(d) < 0.2)),
        "z_exp_short_by_0.2m": float(np.mean(d > 0.2)),
        "z_exp_long_by_0.2m": float(np.mean(d < -0.2)),
    }


def picture(grid: sm.OccupancyGrid, log: sm.sonar.ring.SonarLog) -> None:
    fig, ax = plot.figure(figsize=(7, 5.5))
    shown = ax.imshow(
        grid.probability, origin="lower", extent=grid.extent, cmap="gray_r", vmin=0, vmax=1
    )
    plot.colour_bar(shown, ax, "P(occupied)")
    ax.plot(log.poses[:, 0], log.poses[:, 1], "r-", lw=1, label="odometry")
    ax.set_title("Pioneer 3-DX corridor: [PR] Table 9.2 cone map from 8 sonars")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(False)
    plot.crop_to_known(ax, grid)
    plot.scale_bar(ax)
    ax.legend(loc="lower right")
    plot.save(fig, IMG / "sonar-pioneer-map.png")


# --- SCITOS -------------------------------------------------------------------------------------


def isolated_short(z: np.ndarray) -> float:
    """The share of readings below half of both ring neighbours (a ghost's signature)."""
    left, right = np.roll(z, 1, axis=1), np.roll(z, -1, axis=1)
    return float(np.mean(z < 0.5 * np.minimum(left, right)))


def room() -> sm.OccupancyGrid:
    """A 6 m x 4 m room of 5 cm cells with a cupboard and a pillar."""
    data = np.zeros((82, 122), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[1:13, 40:70] = 100
    data[50:56, 90:96] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def wall_following(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    """Poses of a robot following the walls clockwise, as the UCI robot did: 0.4-0.9 m from the
    nearest obstacle (the SCITOS base is 0.58 m across), heading along it, the wall on the
    left."""
    d = sm.distance_transform(grid).astype(float)
    gy, gx = np.gradient(d)
    ok = np.argwhere((d >= 0.4) & (d <= 0.9) & (np.hypot(gx, gy) > 0))
    pick = ok[rng.integers(0, len(ok), n)]
    away = np.arctan2(gy[pick[:, 0], pick[:, 1]], gx[pick[:, 0], pick[:, 1]])
    xy = (pick[:, ::-1] + 0.5) * grid.resolution
    return np.column_stack([xy, sm.wrap_angle(away + np.pi / 2)])


def scitos() -> dict[str, Any]:
    log = read_scitos(SONAR_DATA / "scitos_g5_ring24.data")
    rows = [
        {
            "source": "real SCITOS G5 (UCI, 5,456 rings)",
            "no_echo": log.no_echo_share(),
            "isolated_short": isolated_short(log.ranges),
            "median_m": float(np.median(np.minimum(log.ranges, 5.0))),
        }
    ]
    grid, ring = room(), log.ring
    poses = wall_following(grid, 3000, np.random.default_rng(0))
    noise = mixture(ring.max_range)
    for label, critical, beyond, schedule in [
        ("every surface echoes, sequential", None, "lost", "sequential"),
        ("specular 30 deg, lost, sequential", CRITICAL, "lost", "sequential"),
        ("specular 30 deg, bounce, sequential", CRITICAL, "bounce", "sequential"),
        ("specular 30 deg, bounce, 6 at once (9 Hz)", CRITICAL, "bounce", "groups:6"),
        ("specular 30 deg, bounce, 12 at once", CRITICAL, "bounce", "groups:12"),
    ]:
        sim = sm.RingSimulator(grid, ring, noise, critical_angle=critical, beyond=beyond)
        out = sim.simulate(poses, schedule, rng=1)
        z = np.where(out.ranges >= ring.max_range, np.inf, out.ranges)
        rows.append(
            {
                "source": f"simulated: {label}",
                "no_echo": float(np.mean(~np.isfinite(z))),
                "isolated_short": isolated_short(z),
                "median_m": float(np.median(np.minimum(z, 5.0))),
                "crosstalk": out.crosstalk_fraction,
                "scan_time_s": sim.scan_time(schedule),
            }
        )
    return {"rows": rows}


# --- the ultrasound question --------------------------------------------------------------------


def coverage(mcl: MonteCarloLocalization, truth: np.ndarray) -> bool:
    """Whether the reference pose lies in the 95 % region of the cloud's Gaussian."""
    w = mcl.weights / mcl.weights.sum()
    p = mcl.particles
    mean_theta = np.arctan2((w * np.sin(p[:, 2])).sum(), (w * np.cos(p[:, 2])).sum())
    mean = np.array([(w * p[:, 0]).sum(), (w * p[:, 1]).sum(), mean_theta])
    d = p - mean
    d[:, 2] = sm.wrap_angle(d[:, 2])
    cov = (w[:, None] * d).T @ d + np.diag([1e-8, 1e-8, 1e-10])
    e = truth - mean
    e[2] = sm.wrap_angle(e[2])
    return bool(e @ np.linalg.solve(cov, e) <= 7.815)  # chi-square, 3 dof, 95 %


def sensor_models(grid, world, train_scans, train_poses) -> dict[str, Any]:
    """The models of one world, each fitted by EM on simulated training rings."""
    ring = train_scans[0].ring
    models = {}
    cones = [("sonar beam, cone", None, "lost")]
    if world["critical_angle"] is not None:
        cones.append(("sonar beam, specular cone", world["critical_angle"], world["beyond"]))
    for label, critical, beyond in cones:
        fit = sm.SonarBeamParams.fit(
            train_scans,
            train_poses,
            grid,
            opening=ring.opening,
            critical_angle=critical,
            beyond=beyond,
        )
        models[label] = fit.params.bind(grid, theta_bins=120)
    distance = sm.distance_transform(grid)
    z = np.stack([s.ranges for s in train_scans])
    axes = sm.compose(np.repeat(train_poses, len(ring), axis=0), np.tile(ring.mounts, (len(z), 1)))
    zz = z.ravel()
    ok = np.isfinite(zz) & (zz < ring.max_range)
    ends = axes[ok, :2] + zz[ok, None] * np.column_stack([np.cos(axes[ok, 2]), np.sin(axes[ok, 2])])
    cells = np.floor(grid.world_to_cell(ends)).astype(int)
    on = grid.contains(cells)
    d = np.full(len(cells), 2.0)
    d[on] = np.minimum(distance[cells[on, 1], cells[on, 0]], 2.0)
    field = sm.LikelihoodFieldParams.fit(d, ring.max_range, 2.0).params
    models["likelihood field, axis end point"] = sm.SonarLikelihoodFieldModel(grid, field)
    return models


def localize(log, grid, model, scans, motion_model, seed, start) -> dict[str, Any]:
    reference = log.poses
    motion = log.odometry_motion()
    kld = KLDSampling(**GLOBAL_KLD)
    mcl = MonteCarloLocalization(
        grid, model, motion_model, 10_000, max_beams=None, rng=seed, kld=kld, min_ess=0.3
    )
    if start == "global":
        mcl.initialize_global()
    else:  # tracking, as run_localization starts it
        mcl.initialize(reference[0], np.diag([0.1, 0.1, 0.05]) ** 2)
    estimates, covered = [], []
    t0 = time.perf_counter()
    for k in range(len(log)):
        if k > 0 and np.isfinite(motion[k]).all():
            mcl.predict(motion[k])
        mcl.update(scans[k])
        estimates.append(mcl.estimate()[0])
        covered.append(coverage(mcl, reference[k]))
    seconds = time.perf_counter() - t0
    est = np.array(estimates)
    info = score_trajectory(est, reference)
    at = info["converged_at_scan"]
    info["coverage_once_converged"] = float(np.mean(covered[at:])) if at is not None else None
    info["coverage_after_first"] = (
        float(np.mean(covered[info["first_within_at_scan"] :]))
        if info["first_within_at_scan"] is not None
        else None
    )
    info["ms_per_update"] = 1e3 * seconds / len(log)
    info["errors"] = np.hypot(*(est[:, :2] - reference[:, :2]).T).round(4).tolist()
    return info


def ultrasound(seeds: int) -> list[dict[str, Any]]:
    rows = []
    ring = sm.SonarRing.uniform(24, radius=0.2, max_range=RANGE)
    for name, path in LOGS.items():
        if not path.is_file():
            print(f"{name}: {path} absent, skipped")
            continue
        log = read_log(path)
        map_scans, fit_scans, _ = held_out_split(len(log))
        grid = build_map(log.select(map_scans), 0.05).grid
        motion_model = settings_for(mixture(RANGE), GLOBAL_START | PER_LOG[name]).motion
        for world_name, world in WORLDS.items():
            sim = sm.RingSimulator(
                grid,
                ring,
                mixture(10.0),
                critical_angle=world["critical_angle"],
                beyond=world["beyond"],
            )
            train = sim.simulate(log.poses[fit_scans], world["schedule"], rng=100)
            test = sim.simulate(log.poses, world["schedule"], rng=200)
            models = sensor_models(grid, world, train.scans(), log.poses[fit_scans])
            runs = [("global", seed) for seed in range(seeds)] + [("tracking", 0)]
            for label, model in models.items():
                for start, seed in runs:
                    info = localize(log, grid, model, test.scans(), motion_model, seed, start)
                    row = {"log": name, "world": world_name, "model": label, "seed": seed}
                    row["start"] = start
                    print(row | {k: v for k, v in info.items() if k != "errors"}, flush=True)
                    rows.append(row | info | {"crosstalk": test.crosstalk_fraction})
    return rows


COLOURS = {
    "sonar beam, cone": "tab:blue",
    "sonar beam, specular cone": "tab:green",
    "likelihood field, axis end point": "tab:orange",
}


def error_picture(rows: list[dict[str, Any]]) -> None:
    """Error along each log from the tracking start, per world and model."""
    logs = list(dict.fromkeys(r["log"] for r in rows))
    fig, axes = plot.figure(len(logs), 2, figsize=(11, 3.2 * len(logs)), squeeze=False)
    for i, name in enumerate(logs):
        for j, world in enumerate(WORLDS):
            ax = axes[i, j]
            for r in rows:
                if (r["log"], r["world"], r["start"]) == (name, world, "tracking"):
                    errors = np.maximum(r["errors"], 1e-3)
                    ax.semilogy(errors, lw=0.7, color=COLOURS[r["model"]], label=r["model"])
            ax.axhline(0.2, color="k", lw=0.5, ls="--")
            ax.set_title(f"{name}, {world}, tracking start")
            ax.set_xlabel("scan")
            ax.set_ylabel("position error [m]")
            ax.set_ylim(1e-3, 30)
            ax.legend(fontsize=7, loc="upper right")
    plot.save(fig, IMG / "sonar-localization.png")


def cm(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def ultrasound_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| log | world | model | start | converged | median first within (scan) | median share "
        "within after | median RMSE after first within (cm) | median RMSE once converged (cm) | "
        "coverage of the true pose by the 95 % region, after first within | crosstalk share | "
        "ms an update |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = dict.fromkeys((r["log"], r["world"], r["model"], r["start"]) for r in rows)
    for key in keys:
        group = [r for r in rows if (r["log"], r["world"], r["model"], r["start"]) == key]
        first = [r["first_within_at_scan"] for r in group if r["first_within_at_scan"] is not None]
        share = [r["within_after_first"] for r in group if r["within_after_first"] is not None]
        good = [r["rmse_m"] for r in group if r["converged"]]
        after = [r["rmse_after_first_m"] for r in group if r["rmse_after_first_m"] is not None]
        cover = median([r["coverage_after_first"] for r in group if r["coverage_after_first"]])
        within = median(share)
        lines.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {len(good)} of {len(group)} | "
            f"{median(first) if first else '-'} | "
            f"{'-' if within is None else f'{within:.1%}'} | {cm(median(after))} | "
            f"{cm(median(good))} | {'-' if cover is None else f'{cover:.0%}'} | "
            f"{group[0]['crosstalk']:.1%} | "
            f"{np.median([r['ms_per_update'] for r in group]):.0f} |"
        )
    return lines


def report(results: dict[str, Any], seeds: int) -> str:
    lines = [
        "# Sonar: real rings, and will the likelihood field work for ultrasound?",
        "",
        f"`python docs/sonar.py --seeds {seeds}` ({time.strftime('%Y-%m-%d')}; {machine()}).",
        "",
    ]
    if "pioneer" in results:
        p = results["pioneer"]
        lines += [
            "## Pioneer 3-DX corridor: a cone map and the sonar beam model fitted on it",
            "",
            f"{p['scans']} rings of the 8 front transducers ({p['readings']} readings, "
            f"{p['no_echo_share']:.1%} without echo); the map from the odometry with [PR] Table "
            f"9.2's cone (15 deg, alpha 0.1 m; {p['map']['hits']} arcs, {p['map']['cleared']} "
            "no-echo cones cleared). **In-sample**: the beam model is fitted by EM on the same "
            "readings and map that the map was built from (the corridor has no other map), so "
            "these are not held-out figures.",
            "",
            "![Pioneer sonar map](img/sonar-pioneer-map.png)",
            "",
            "| z* from | z_hit | z_short | z_max | z_rand | sigma_hit (m) | lambda_short | mean "
            "log p per reading | echoes within 0.2 m of z* | z* short by > 0.2 m | z* long by "
            "> 0.2 m |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for label, f in p["fits"].items():
            lines.append(
                f"| {label} | {f['z_hit']:.3f} | {f['z_short']:.3f} | {f['z_max']:.3f} | "
                f"{f['z_rand']:.3f} | {f['sigma_hit']:.3f} | {f['lambda_short']:.3f} | "
                f"{f['log_likelihood_per_reading']:.3f} | {f['within_0.2m']:.1%} | "
                f"{f['z_exp_short_by_0.2m']:.1%} | {f['z_exp_long_by_0.2m']:.1%} |"
            )
        lines += ["", *PIONEER_READING, ""]
    if "scitos" in results:
        s = results["scitos"]
        lines += [
            "## SCITOS G5 24-ring: real failure rates next to the simulator's",
            "",
            "The real ring's readings (UCI, no poses, no map) against 3,000 simulated rings in a "
            "6 m x 4 m room (a cupboard, a pillar) from poses of a robot following its walls "
            "clockwise as the UCI robot did (0.4-0.9 m from the nearest obstacle, heading along "
            "it), the transducer noise "
            + ", ".join(f"{k} {v}" for k, v in NOISE.items())
            + ". *No echo* = 5 m readings; *isolated short* "
            "= below half of both ring neighbours (a ghost or crosstalk's signature).",
            "",
            "| source | no echo | isolated short | median reading (m) | crosstalk | s a scan |",
            "|---|---|---|---|---|---|",
        ]
        for r in s["rows"]:
            lines.append(
                f"| {r['source']} | {r['no_echo']:.1%} | {r['isolated_short']:.1%} | "
                f"{r['median_m']:.2f} | "
                + (
                    f"{r['crosstalk']:.1%} | {r['scan_time_s']:.3f} |"
                    if "crosstalk" in r
                    else "- | - |"
                )
            )
        lines += ["", *SCITOS_READING, ""]
    if "ultrasound" in results:
        lines += [
            "## Will it work for ultrasound sensors?",
            "",
            f"A simulated ring of 24 transducers (15 deg, {RANGE:g} m, on a 0.2 m circle) read "
            "at every scan's corrected pose of the Intel and FR079 logs, on the map of the even "
            "scans (the same map for the simulation and the filter: no map error); readings drawn "
            "from the beam mixture "
            + ", ".join(f"{k} {v}" for k, v in NOISE.items())
            + " around the cone's z*. Each model fitted by EM on simulated rings at the scans "
            "1 mod 4 (another seed), then a global start (10,000 particles over the free cells) "
            "on each seed and a tracking start (a Gaussian of 0.1 m and 0.05 rad about the first "
            "reference pose) on seed 0; KLD-adaptive (at least 3,000 particles), updates "
            "annealed to keep 30 % effective, the raw "
            "odometry with the project's global-start noise (FR079: alpha3 4, as in "
            "docs/localization.md), all 24 readings untempered, "
            "the sonar beam model on a 120-heading cone table. *Converged* = within 0.2 m and "
            "0.1 rad of the reference and staying within to the end. *Coverage* = the share of "
            "scans from the first within whose reference pose lies in the 95 % region of the "
            "particle cloud's Gaussian (95 % when calibrated, less when overconfident).",
            "",
        ]
        lines += ultrasound_table(results["ultrasound"])
        lines += [
            "",
            "![errors along the logs, tracking start](img/sonar-localization.png)",
            "",
        ]
        lines += ULTRASOUND_READING
    return "\n".join(lines) + "\n"


PIONEER_READING = [
    "Reading the table (the share columns are of the echoed readings, against the plain "
    "cone's or the ray's z*). The map is what [PR] Table 9.2 makes of 8 sonars and drifting "
    "odometry: each reading draws its arc across the whole cone, so a wall 2 m away becomes an "
    "arc 0.5 m wide, and the arcs of other poses stand in front of the walls. Against that map "
    "the cone's z* is too short for almost half of the echoes, and the EM gives half the "
    "weight to random readings whatever z* it is given; the single axis ray explains the "
    "readings better than the cone (it ignores the smeared arcs at the cone's edges), and "
    "specular walls change little. The sonar beam model fitted on a map made from the same "
    "sonar measures that map's errors more than the sensor: a fair fit needs a map whose "
    "walls are where they are (a laser map or a plan), which this log does not have.",
]
SCITOS_READING = [
    "Reading the table. The real ring reads no echo 13.8 % of the time. A room where every "
    "surface echoes gives 2 %; specular walls (30 degrees) give 25 % lost, 19 % with one "
    "mirror bounce, and firing six at once (the only way to read 24 transducers at 9 Hz: "
    "one reading to 5 m takes 29 ms, 24 of them 0.70 s) turns some lost pings into crosstalk "
    "(3.4 % of the readings), 16.7 % without echo. The real rate lies between the diffuse and "
    "the specular simulations, nearest the specular ones fired in groups; the simulated "
    "isolated short readings (4.6-6.7 %) are two to three times the real 2.2 %: the assumed "
    "noise's 7 % short and 6 % random readings, not the geometry, make most of them (the "
    "diffuse, sequential row has no crosstalk and still 4.6 %). A simulated room is not the "
    "UCI room: these are orders of magnitude to compare, not a fit.",
]
ULTRASOUND_READING = [
    "The answer: **no, not as the field stands.** On the end points of the cones' axes the "
    "likelihood field keeps a 24-transducer ring within 0.2 m for 77 % of the Intel log from "
    "a tracking start even in the ideal world (no specular walls, no crosstalk), 58 % from a "
    "global start (RMSE from the first within 0.4 m tracking, 6.3 m global); on FR079 it "
    "never finds the robot from a global start (0 of 4 runs) and tracks 95 % of the log at "
    "8-10 cm. Its *converged* count is a technicality: within over the last 10 of Intel's 910"
    " scans. The sonar beam model on the exact cone keeps 96-99.7 % of both logs within at "
    "2-8 cm and finds the robot globally on 9 of 12 runs (FR079's seed 0 never does, in "
    "either world: 5 m of range in long corridors). Why: a sonar's echo comes from the "
    "nearest surface anywhere in its cone, up to z sin 7.5 deg (13 cm a metre) off the axis, "
    "and on an oblique wall nearer than the axis meets it; the field scores the axis end "
    "point as if the echo came from straight ahead, so at the true pose many end points lie "
    "off the walls and the field's peak moves. Specular walls and crosstalk (4.1 % of Intel's"
    " readings, 1.9 % of FR079's) cost the plain-cone beam model little (96-97 % within on "
    "Intel, 7-8 cm), and a beam model whose cone knows the critical angle does best of all "
    "(99.3-99.7 %, 2-4 cm): the lost pings and their long readings are then part of z*, not "
    "noise. Coverage: the true pose lies in the cloud's 95 % region on 100 % of Intel's scans"
    " and 89-91 % of FR079's under the beam model (near calibrated; slightly overconfident on"
    " FR079), 71-80 % under the field on FR079. Limits of the experiment: the rings are "
    "simulated on the very map the filter uses (no map error, unlike the Pioneer log above), "
    "with one assumed noise mixture; the field is the cheaper model (3-4 ms an update against"
    " 9-15 ms).",
]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--part", choices=("pioneer", "scitos", "ultrasound"), action="append")
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args()
    saved = ROOT / "docs" / "sonar.json"
    results = json.loads(saved.read_text()) if saved.is_file() else {}
    parts = args.part or ["pioneer", "scitos", "ultrasound"]
    if not args.report_only:
        if not SONAR_DATA.is_dir():
            print(f"{SONAR_DATA} absent: the Pioneer and SCITOS parts are skipped")
            parts = [p for p in parts if p == "ultrasound"]
        if "pioneer" in parts:
            results["pioneer"] = pioneer()
        if "scitos" in parts:
            results["scitos"] = scitos()
        if "ultrasound" in parts:
            results["ultrasound"] = ultrasound(args.seeds)
        saved.write_text(json.dumps(results, indent=1))
    if "ultrasound" in results:
        error_picture(results["ultrasound"])
    seeds = max((r["seed"] + 1 for r in results.get("ultrasound", [])), default=0)
    (ROOT / "docs" / "sonar.md").write_text(report(results, seeds))


if __name__ == "__main__":
    main()
