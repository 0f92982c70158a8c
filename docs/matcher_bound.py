"""How close the matchers come to the Cramér-Rao bound, on simulated scans with exact truth.
Writes ``docs/matcher_bound.md`` and ``docs/matcher_bound.json``.

Run from the repository root: ``python docs/matcher_bound.py [--scans N] [--seeds S ...]``
(each seed draws the noise and the starts anew). For each log (Intel
embedded, Freiburg 079 from ``../shared/data`` when present): the map of its scans, then at N of
its corrected poses a scan simulated on that map (the exact caster's z* at the log's bearings,
the log's max range), with noise (a) Gaussian, sigma 1 cm, and (b) the beam model learned on the
log ([PR] Table 6.2's EM: its hits, short, max and random readings). The matcher
(:class:`sensormodels.matching.ScanMatcher`, the likelihood field of the map with sigma_hit
the noise's, the correlative search then Gauss-Newton) starts 5 cm / 2 degrees off the truth.
The bound of each scan (:func:`sensormodels.cramer_rao.pose_bound`) is the covariance no
unbiased estimator beats; its median translation error is that of draws from N(0, bound) at
every scan, to compare with the matcher's median. The target of the relations issue: within
1.3x.

Measured first (2026-12-17): started at the truth itself, the matcher moves 4.4 cm off (Intel,
scan 500, 1 cm noise), so its error here is a bias of its own, not the noise. On noise-free
scans (Intel, every 60th pose: 16) it moves 3.6 cm (median) and the likelihood field scores its
pose above the truth on 12 of 16: the field's optimum is off the truth. The reason: the field
measures end points against the centres of occupied cells, while the ray caster's walls are the
cells' faces, half a cell (2.5 cm) nearer. So the scans are simulated both ways (``WALLS``):
with walls through the cells' centres the matcher's error falls 4-7x (10 scans: Intel 6.05 to
0.93 cm at 1 cm noise) and what is left is the matcher's own. The column "then on the squares"
refines the matcher's pose on the signed distance to the occupied squares
(:class:`sensormodels.square_distance.SquareDistance`), the surface of the faces' truth; the
column "beam ML" is :class:`sensormodels.beam_matching.BeamMatcher`, the beam model's maximum
likelihood from the same start.

Scan to scan: pairs of consecutive corrected poses, both scans simulated, the library's
scan-to-scan matcher (:func:`sensormodels.matching.match_scans`) and point-to-line ICP from 5 cm
/ 2 degrees off the true relative pose, and the matcher's pose refined on the two scans'
polylines (:func:`sensormodels.icp.point_to_polyline`); against two bounds:
:func:`sensormodels.cramer_rao.relative_bound` (the walls known, each scan's information from
the beams ending where the other scan sees) and
:func:`sensormodels.cramer_rao.unknown_walls_bound` (each straight run of cell faces a line
of unknown offset and turn, as a matcher must learn the walls from the scans). A control world
beside the logs' maps: boxes along the grid (no staircases: every wall a long straight run),
poses drawn in its free space, motions up to 10 cm / 3 degrees, the Intel log's beams and
learned noise.

Measured first (2026-12-25, Intel, 60 pairs, 1 cm noise): with the reference scan noise-free
and only the new scan noisy, the polyline refinement's median error was 2.4 mm against 0.9 mm,
the new scan's own bound against the known map: the map's diagonal walls are staircases of
5 cm cells, which a scan's samples (one a degree) do not resolve; the bound with the walls known
counts the steps' faces. In the control world of straight walls the same refinement came to
1.11-1.18x the bound on samples of 60 pairs (match_scans 2.64x), but to 1.53-1.66x on the tables'
100 pairs (seeds 0 and 1): the median over pairs moves this much with the poses drawn, and the
straight walls do not bring the refinement to the bound.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

import sensormodels as sm
from sensormodels import learning
from sensormodels.beam_matching import BeamMatcher
from sensormodels.cramer_rao import WallRuns, pose_bound, relative_bound, unknown_walls_bound
from sensormodels.geometry import relative
from sensormodels.icp import point_to_line, point_to_polyline
from sensormodels.matching import ScanMatcher, match_scans
from sensormodels.square_distance import SquareDistance

sys.path.insert(0, str(Path(__file__).parent))
from _logs import LOGS, ROOT, machine

OUT = ROOT / "docs" / "matcher_bound"
#: Where the simulated walls are: the faces of the occupied cells (the ray caster's, and the
#: beam model's z*), or the planes through their centres (the likelihood field's: a map built
#: from scans puts end points anywhere in a cell, on average at its centre).
WALLS = ("cell faces", "cell centres")
START_OFF = (0.05, 0.05, np.radians(2.0))


@functools.cache
def log_map_noises(
    name: str,
) -> tuple[sm.ScanLog, sm.OccupancyGrid, dict[str, sm.BeamParams]]:
    """The log ``name``, the map of its scans and its noises (:func:`noises`), read, built and
    learned once for every table and seed that uses them."""
    log = sm.read_log(LOGS[name])
    grid = sm.build_map(log, 0.05).grid
    return log, grid, noises(log, grid)


def noises(log: sm.ScanLog, grid: sm.OccupancyGrid) -> dict[str, sm.BeamParams]:
    """The two noises: 1 cm Gaussian, and the beam model learned on the log's odd scans."""
    odd = np.arange(1, len(log), 2)
    learned = learning.fit_laser(log, grid, "beam", odd).params
    one_cm = sm.BeamParams(1.0, 0.0, 0.0, 0.0, sigma_hit=0.01, lambda_short=1.0,
                           max_range=log.range_max)  # fmt: skip
    return {"1 cm Gaussian": one_cm, "learned beam model": learned}


def to_centres(
    caster: sm.RayCaster, grid: sm.OccupancyGrid, sensor: np.ndarray, angles: np.ndarray,
    z: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The ranges ``z`` (the caster's: to the face of the first occupied cell) carried on to the
    plane through that cell's centre parallel to the face: half a cell further along the face's
    normal, at most one cell along the ray (a grazing ray)."""
    heading = sensor[2] + angles
    dx, dy = np.cos(heading), np.sin(heading)
    gx = (sensor[0] + z * dx - grid.origin[0]) / grid.resolution
    gy = (sensor[1] + z * dy - grid.origin[1]) / grid.resolution
    on_x_face = np.abs(gx - np.round(gx)) < np.abs(gy - np.round(gy))
    normal = np.where(on_x_face, np.abs(dx), np.abs(dy))
    extra = np.minimum(0.5 * grid.resolution / np.maximum(normal, 1e-9), grid.resolution)
    return np.where(z < caster.max_range, np.minimum(z + extra, caster.max_range), z)


def one_scan(
    caster: sm.RayCaster, matcher: ScanMatcher, squares: SquareDistance, ml: BeamMatcher,
    log: sm.ScanLog, truth: np.ndarray, rng: np.random.Generator, centres: bool,
) -> tuple[float, float, float, float, float, np.ndarray]:  # fmt: skip
    """On one simulated scan: the field matcher's translation and rotation errors, the
    translation error after the square refinement, the beam ML matcher's translation and
    rotation errors, and the bound; the walls at the occupied cells' faces (the caster's) or
    through their centres (the field's)."""
    params, angles = ml.params, log.angles
    expected = caster.cast([truth], angles, sensor_pose=log.sensor_pose)[0]
    if centres:
        sensor = sm.compose(truth, log.sensor_pose)
        expected = to_centres(caster, matcher.model.grid, sensor, angles, expected)
    ranges = params.sample(expected, rng)
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=log.range_max)
    start = truth + rng.choice([-1, 1], 3) * START_OFF
    got = matcher.match(scan, start, log.sensor_pose).pose
    reach = max(squares.grid.resolution, 2 * params.sigma_hit)  # a cell, or two sigma of noise
    on_squares = squares.refine(scan, got, log.sensor_pose, reach=reach) - truth
    best = ml.match(scan, start, log.sensor_pose).pose - truth
    bound = pose_bound(caster, params, truth, angles, log.sensor_pose)
    move, turn = errors(got - truth)
    return move, turn, float(np.hypot(*on_squares[:2])), *errors(best), bound


def errors(off: np.ndarray) -> tuple[float, float]:
    """Translation and rotation error of a pose difference."""
    return float(np.hypot(off[0], off[1])), float(
        np.abs(np.arctan2(np.sin(off[2]), np.cos(off[2])))
    )


def bound_medians(bounds: list[np.ndarray], rng: np.random.Generator) -> tuple[float, float]:
    """Median translation and rotation error of draws from N(0, bound), 200 a scan."""
    moves, turns = [], []
    for b in bounds:
        if not np.isfinite(np.diag(b)).all():
            continue
        draws = rng.multivariate_normal(np.zeros(3), b, 200)
        moves.append(np.hypot(draws[:, 0], draws[:, 1]))
        turns.append(np.abs(draws[:, 2]))
    return float(np.median(np.concatenate(moves))), float(np.median(np.concatenate(turns)))


def rows_for(name: str, scans: int, seed: int) -> list[dict[str, Any]]:
    log, grid, learned = log_map_noises(name)
    caster = sm.RayCaster(grid, "exact", max_range=log.range_max)
    squares = SquareDistance(grid)
    picks = np.linspace(0, len(log) - 1, scans).astype(int)
    rows = []
    cases = [(w, label, params) for w in WALLS for label, params in learned.items()]
    for walls, label, params in cases:
        field = sm.LikelihoodFieldParams(0.9, 0.1, max(params.sigma_hit, 0.01), log.range_max, 1.0)
        matcher = ScanMatcher(sm.LikelihoodFieldModel(grid, field))
        ml = BeamMatcher(grid, params)
        rng = np.random.default_rng(seed)
        runs = [
            one_scan(caster, matcher, squares, ml, log, log.poses[k], rng, walls == "cell centres")
            for k in picks
        ]
        moves, turns, square_moves, ml_moves, ml_turns = (
            np.array(c) for c in list(zip(*runs, strict=True))[:5]
        )
        bound_move, bound_turn = bound_medians([r[5] for r in runs], rng)
        rows.append(
            {
                "log": name,
                "walls": walls,
                "noise": label,
                "sigma_hit": params.sigma_hit,
                "scans": len(picks),
                "matcher_median_m": float(np.median(moves)),
                "matcher_median_rad": float(np.median(turns)),
                "bound_median_m": bound_move,
                "bound_median_rad": bound_turn,
                "ratio_translation": float(np.median(moves)) / bound_move,
                "squares_median_m": float(np.median(square_moves)),
                "ratio_squares": float(np.median(square_moves)) / bound_move,
                "ratio_rotation": float(np.median(turns)) / bound_turn,
                "ml_median_m": float(np.median(ml_moves)),
                "ml_median_rad": float(np.median(ml_turns)),
                "ratio_ml": float(np.median(ml_moves)) / bound_move,
                "ratio_ml_rotation": float(np.median(ml_turns)) / bound_turn,
            }
        )
        print(rows[-1], flush=True)
    return rows


def pair_rows_for(name: str, pairs: int, seed: int) -> list[dict[str, Any]]:
    """Scan to scan: consecutive corrected poses of the log, both scans simulated (walls at the
    cells' faces) with the same noise (:func:`pair_rows`)."""
    log, grid, learned = log_map_noises(name)
    picks = np.linspace(0, len(log) - 2, pairs).astype(int)
    poses = [(log.poses[k], log.poses[k + 1]) for k in picks]
    return pair_rows(name, log, grid, learned, poses, seed)


def box_rows(pairs: int, seed: int) -> list[dict[str, Any]]:
    """Scan to scan in the control world (:func:`boxes`), the Intel log's beams and noises."""
    log, _, learned = log_map_noises("Intel")
    world, rng = boxes(), np.random.default_rng(seed)
    free = np.argwhere(ndimage.minimum_filter(world.state, size=13) == sm.CellState.FREE)
    poses = []
    for r, c in free[rng.choice(len(free), pairs, replace=False)]:
        a = np.array([(c + 0.5) * world.resolution, (r + 0.5) * world.resolution,
                      rng.uniform(-np.pi, np.pi)])  # fmt: skip
        motion = rng.uniform(-1, 1, 3) * np.array([0.1, 0.1, np.radians(3)])
        poses.append((a, sm.compose(a, motion)))
    return pair_rows("boxes (control)", log, world, learned, poses, seed)


def boxes() -> sm.OccupancyGrid:
    """The control world: 20 m x 20 m of 5 cm cells, walls three cells thick around 25 boxes
    (0.2-2 m a side) placed at random (seed 5): every wall along the grid."""
    data = np.zeros((400, 400), dtype=np.int8)
    data[:3, :] = data[-3:, :] = data[:, :3] = data[:, -3:] = 100
    rng = np.random.default_rng(5)
    for _ in range(25):
        x, y = rng.integers(20, 360, 2)
        w, h = rng.integers(4, 40, 2)
        data[y : y + h, x : x + w] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def pair_rows(
    name: str, log: sm.ScanLog, grid: sm.OccupancyGrid, cases: dict[str, sm.BeamParams],
    poses: list[tuple[np.ndarray, np.ndarray]], seed: int,
) -> list[dict[str, Any]]:  # fmt: skip
    """Both scans of each pair of ``poses`` simulated on ``grid`` (walls at the cells' faces)
    with each noise of ``cases``; the library's scan-to-scan matcher and point-to-line ICP from
    5 cm / 2 degrees off the true relative pose, the matcher's pose refined on the polylines;
    against both scan-to-scan bounds."""
    caster = sm.RayCaster(grid, "exact", max_range=log.range_max)
    runs = WallRuns(caster)
    rows = []
    for label, params in cases.items():
        rng = np.random.default_rng(seed)
        found: dict[str, list[tuple[float, float]]] = {"matcher": [], "icp": [], "polyline": []}
        known, unknown = [], []
        for a, b in poses:
            ref, scan = (simulated(caster, params, log, pose, rng) for pose in (a, b))
            truth = relative(a, b)
            start = truth + rng.choice([-1, 1], 3) * START_OFF
            matched = match_scans(ref, scan, start, log.sensor_pose).pose
            found["matcher"].append(errors(matched - truth))
            found["icp"].append(errors(point_to_line(ref, scan, start, log.sensor_pose) - truth))
            refined = point_to_polyline(ref, scan, matched, log.sensor_pose)
            found["polyline"].append(errors(refined - truth))
            known.append(relative_bound(caster, params, a, b, log.angles, log.sensor_pose))
            unknown.append(
                unknown_walls_bound(caster, params, a, b, log.angles, log.sensor_pose, runs)
            )
        bound_move, bound_turn = bound_medians(known, rng)
        walls_move, walls_turn = bound_medians(unknown, rng)
        row = {"log": name, "noise": label, "pairs": len(poses), "bound_median_m": bound_move,
               "bound_median_rad": bound_turn, "unknown_walls_median_m": walls_move,
               "unknown_walls_median_rad": walls_turn}  # fmt: skip
        for key, values in found.items():
            moves, turns = np.array(values).T
            row |= {f"{key}_median_m": float(np.median(moves)),
                    f"{key}_median_rad": float(np.median(turns))}  # fmt: skip
        rows.append(row)
        print(row, flush=True)
    return rows


def simulated(
    caster: sm.RayCaster, params: sm.BeamParams, log: sm.ScanLog, pose: np.ndarray,
    rng: np.random.Generator,
) -> sm.LaserScan:  # fmt: skip
    """A scan of ``params``' noise at robot pose ``pose``, walls at the cells' faces."""
    expected = caster.cast([pose], log.angles, sensor_pose=log.sensor_pose)[0]
    ranges = params.sample(expected, rng)
    return sm.LaserScan.from_angles(ranges, log.angles, range_min=0.0, range_max=log.range_max)


def report(runs: dict[int, tuple[list[dict[str, Any]], list[dict[str, Any]]]], scans: int) -> None:
    seeds = " ".join(str(k) for k in runs)
    lines = [
        "# Matchers against the Cramér-Rao bound",
        "",
        f"`python docs/matcher_bound.py --scans {scans} --seeds {seeds}` "
        f"({time.strftime('%Y-%m-%d')}; machine: {machine()}). Simulated scans with exact truth "
        "at the logs' corrected poses, on the maps of their scans; the matchers from 5 cm / 2 "
        "degrees off. Median errors over the scans; the bound's median is that of draws from "
        "each scan's bound (the script's notes). Target (relations issue): within 1.3x the "
        "bound's median, scan to map and scan to scan, at 1 cm noise and the learned noise. "
        "One table a seed of the noise and the starts.",
        "",
        "Scan to scan has two bounds: the walls known (each scan's information from the beams "
        "ending where the other sees: `cramer_rao.relative_bound`), and the walls unknown, as "
        "they are to a matcher (`cramer_rao.unknown_walls_bound`: each straight run of cell "
        "faces a line whose offset and turn are estimated with the pose). On the logs' maps "
        "the second is the larger by the steps of the diagonal walls (staircases of 5 cm "
        "cells) that a beam or two of each scan sees; in the control world (boxes along the "
        "grid, long straight walls) the two nearly agree. The ratio columns give the "
        "matchers' medians over each (known / unknown).",
    ]
    for seed, (rows, pairs) in runs.items():
        lines += ["", f"## Scan to map, seed {seed}", "", *map_lines(rows)]
        lines += ["", f"## Scan to scan, seed {seed}", "", *pair_lines(pairs)]
    OUT.with_suffix(".md").write_text("\n".join(lines) + "\n")
    document = {str(k): {"scan_to_map": v[0], "scan_to_scan": v[1]} for k, v in runs.items()}
    OUT.with_suffix(".json").write_text(json.dumps(document, indent=1) + "\n")
    print("\n".join(lines))


def map_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The scan-to-map table: the field matcher (correlative search and Hector's refinement),
    its pose refined on the squares, and the beam model's maximum likelihood
    (:class:`sensormodels.beam_matching.BeamMatcher`)."""
    lines = [
        "| log | walls | noise | sigma_hit | scans | bound cm | field matcher cm | ratio | then on "
        "the squares cm | ratio | beam ML cm | ratio | bound deg | field matcher deg | beam ML "
        "deg | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['log']} | {r['walls']} | {r['noise']} | {r['sigma_hit']:.4f} | {r['scans']} | "
            f"{100 * r['bound_median_m']:.3f} | {100 * r['matcher_median_m']:.2f} | "
            f"{r['ratio_translation']:.2f} | {100 * r['squares_median_m']:.2f} | "
            f"{r['ratio_squares']:.2f} | **{100 * r['ml_median_m']:.3f}** | "
            f"**{r['ratio_ml']:.2f}** | {np.degrees(r['bound_median_rad']):.4f} | "
            f"{np.degrees(r['matcher_median_rad']):.3f} | {np.degrees(r['ml_median_rad']):.4f} | "
            f"{r['ratio_ml_rotation']:.2f} |"
        )
    return lines


def pair_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The scan-to-scan table: the library's matcher, point-to-line ICP and the matcher's pose
    refined on the polylines, against both bounds (walls known, walls unknown)."""
    lines = [
        "| log | noise | pairs | bound cm, walls known | walls unknown | matcher cm | ratio "
        "(known / unknown) | ICP cm | ratio | then on the polylines cm | ratio | bound deg, "
        "walls known | walls unknown | matcher deg | ICP deg | polylines deg |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        b, u = r["bound_median_m"], r["unknown_walls_median_m"]

        def cells(key: str, r: dict[str, Any] = r, b: float = b, u: float = u) -> str:
            m = r[f"{key}_median_m"]
            return f"{100 * m:.3f} | {m / b:.2f} / {m / u:.2f}"

        lines.append(
            f"| {r['log']} | {r['noise']} | {r['pairs']} | {100 * b:.3f} | {100 * u:.3f} | "
            f"{cells('matcher')} | {cells('icp')} | **{cells('polyline')}** | "
            f"{np.degrees(r['bound_median_rad']):.4f} | "
            f"{np.degrees(r['unknown_walls_median_rad']):.4f} | "
            f"{np.degrees(r['matcher_median_rad']):.4f} | {np.degrees(r['icp_median_rad']):.4f} | "
            f"{np.degrees(r['polyline_median_rad']):.4f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scans", type=int, default=100)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = parser.parse_args()
    runs = {}
    for seed in args.seeds:
        rows, pairs = [], []
        for name, path in LOGS.items():
            if not path.exists():
                print(f"{path} absent: {name} skipped")
                continue
            rows += rows_for(name, args.scans, seed)
            pairs += pair_rows_for(name, args.scans, seed)
        pairs += box_rows(args.scans, seed)
        runs[seed] = (rows, pairs)
    report(runs, args.scans)


if __name__ == "__main__":
    main()
