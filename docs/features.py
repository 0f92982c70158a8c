"""Scan features and map matching on real logs: writes ``docs/features.md``, ``.json`` and pictures.

Run from the repository root: ``python docs/features.py [--part walls|corners|matching]``
(``--report-only`` rewrites the .md from the .json). Parts:

- walls: lines extracted from every scan of the Intel and FR079 corrected logs, placed in the
  world with the corrected poses: their distance to the nearest occupied cell of the map built
  from the same log (median, 90th percentile), and a picture of one scan's features on the map;
- corners: a corner map from the even scans of FR079 (corners placed with the corrected poses,
  clustered), their noise fitted on the even scans, then a particle filter on a piece of the odd
  scans with the corners as range-bearing landmarks of unknown correspondence (each particle
  its most likely landmark), against its reference poses, dead reckoning beside it;
- matching: local maps of 5 consecutive Intel scans matched by global search against the map
  of the even scans (how often the best pose of the coarse grid is the reference's), and a
  picture of one local map next to its best match.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

import sensormodels as sm
from sensormodels import plot
from sensormodels.localization import MonteCarloLocalization
from sensormodels.models.landmark import associate

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, LOGS, ROOT, machine

OUT = ROOT / "docs" / "features.json"
#: FR079's odometry noise as docs/localization.py learned it (alpha3 4.0: its odometry never
#: reports reversing), not tuned here.
MOTION = sm.OdometryMotionModel(0.1, 0.05, 4.0, 0.05)


def _at(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Points ``(K, 2)`` of the frame ``pose`` in the world."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pose[:2] + xy @ np.array([[c, s], [-s, c]])


def _world(log: sm.ScanLog, k: int, xy: np.ndarray) -> np.ndarray:
    """Sensor-frame points ``(K, 2)`` of scan k in the world, by its corrected pose."""
    return _at(sm.compose(log.poses[k], log.sensor_pose), xy)


def _lookup(grid: sm.OccupancyGrid, values: np.ndarray, world: np.ndarray) -> np.ndarray:
    cell = grid.world_to_cell(world)
    on = grid.contains(cell)
    return values[cell[on, 1], cell[on, 0]]


def walls(name: str, path: Path) -> dict[str, Any]:
    log = sm.read_log(path)
    grid = sm.build_map(log, resolution=0.05).grid
    dist = sm.distance_transform(grid, unknown="free")
    offsets, counts, richest = [], np.zeros(3), (-1, 0)
    for k in range(len(log)):
        f = sm.extract_features(log.scan(k))
        counts += list(f.counts().values())
        richest = max(richest, (len(f.corners) + len(f.doors), k))
        t = np.linspace(0, 1, 11)[:, None, None]
        pts = (f.lines[None, :, [5, 6]] * (1 - t) + f.lines[None, :, [7, 8]] * t).reshape(-1, 2)
        offsets.append(_lookup(grid, dist, _world(log, k, pts)))
    d = np.concatenate(offsets)
    if name == "Intel":
        _features_picture(log, grid, richest[1])
    return {
        "scans": len(log),
        "lines_per_scan": counts[0] / len(log),
        "corners_per_scan": counts[1] / len(log),
        "doors_per_scan": counts[2] / len(log),
        "points_checked": int(d.size),
        "median_m": float(np.median(d)),
        "p90_m": float(np.percentile(d, 90)),
        "within_one_cell": float(np.mean(d <= 0.05)),
    }


def _features_picture(log: sm.ScanLog, grid: sm.OccupancyGrid, k: int) -> None:
    scan = log.scan(k)
    f = sm.extract_features(scan)
    fig, ax = plot.figure(figsize=(7, 7))
    ax.imshow(grid.state == 1, origin="lower", extent=grid.extent, cmap="Greys", alpha=0.6)
    ok = np.isfinite(scan.ranges)
    beams = np.column_stack(
        [scan.ranges[ok] * np.cos(scan.angles[ok]), scan.ranges[ok] * np.sin(scan.angles[ok])]
    )
    ax.plot(*_world(log, k, beams).T, ".", ms=2, color="tab:orange", label="beams", zorder=3)
    for row in f.lines:
        ends = _world(log, k, np.array([row[[5, 6]], row[[7, 8]]]))
        ax.plot(*ends.T, "-", color="tab:blue", lw=2, zorder=4)
    if len(f.corners):
        ax.plot(*_world(log, k, f.corners[:, :2]).T, "rs", ms=7, label="corners", zorder=5)
    if len(f.doors):
        ax.plot(*_world(log, k, f.doors[:, :2]).T, "gD", ms=8, label="doors")
    p = log.poses[k]
    ax.set_xlim(p[0] - 7, p[0] + 7)
    ax.set_ylim(p[1] - 7, p[1] + 7)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"Intel scan {k}: lines (blue), corners, doors on the map")
    plot.save(fig, IMG / "features-intel.png", dpi=110)


def corner_map(log: sm.ScanLog, scans: range, radius: float = 0.25, least: int = 3):
    """Corners of ``scans`` in the world, clustered within ``radius``; clusters seen ``least``
    times become landmarks."""
    pts = [_world(log, k, sm.extract_features(log.scan(k)).corners[:, :2]) for k in scans]
    allp = np.vstack(pts)
    pairs = cKDTree(allp).query_pairs(radius, output_type="ndarray")
    graph = sparse.coo_matrix((np.ones(len(pairs)), pairs.T), shape=(len(allp),) * 2)
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    keep = np.flatnonzero(sizes >= least)
    xy = np.array([allp[labels == c].mean(axis=0) for c in keep])
    return sm.LandmarkMap.from_arrays(xy, signatures=np.full(len(xy), 1.0))


def _associated(model, log, k, pose, gate=0.99):
    f = sm.extract_features(log.scan(k)).landmarks()
    f = f[f[:, 2] == 1.0]  # corners
    if len(f) == 0:
        return np.zeros((0, 4))
    a = associate(model, f[:, :3], pose, gate=gate, sensor_pose=log.sensor_pose)
    out = f[a.rows >= 0].copy()
    out[:, 3] = a.rows[a.rows >= 0]
    return out


class MaximumLikelihoodCorners:
    """Corners with unknown correspondence, each particle taking its most likely landmark
    ([PR] 7.5's maximum likelihood correspondence, per particle), a corner that fits none
    scored by ``clutter`` (a density over 10 m x 2 pi): the filter weighs the association
    hypotheses instead of trusting one made at a spread-out estimate."""

    def __init__(self, model: sm.LandmarkModel, clutter: float = 0.05) -> None:
        self.model = model
        self.log_clutter = np.log(clutter / (10.0 * 2 * np.pi))

    def counts(self, corners, *, max_beams=None, poses=None):
        return {"scored": len(corners)}

    def log_likelihood(
        self, corners, poses, *, sensor_pose=(0.0, 0.0, 0.0), max_beams=None, tempering=1.0
    ):
        n_lm = len(self.model.landmarks)
        total = np.zeros(len(poses))
        for f in corners:
            each = np.column_stack([np.repeat(f[None, :3], n_lm, axis=0), np.arange(n_lm)])
            per = self.model.log_parts(
                each, np.arange(n_lm), np.asarray(poses), sm.compose(np.zeros(3), sensor_pose)
            )
            best = per.max(axis=1)
            total += np.logaddexp(best + np.log(0.95), self.log_clutter)
        return tempering * total


def corners(path: Path, piece: int = 400) -> dict[str, Any]:
    log = sm.read_log(path)
    even = range(0, len(log), 2)
    landmarks = corner_map(log, even)
    # The noise, from the even scans' corners associated at their corrected poses.
    start = sm.LandmarkParams(0.1, 0.05, kind="range-bearing").bind(landmarks)
    feats, poses = [], []
    for k in even:
        f = _associated(start, log, k, log.poses[k])
        feats.append(f)
        poses.append(np.repeat(log.poses[k][None], len(f), axis=0))
    fit = sm.LandmarkParams.fit(
        np.vstack(feats), np.vstack(poses), landmarks, sensor_pose=log.sensor_pose
    ).params
    sensor = MaximumLikelihoodCorners(fit.bind(landmarks))
    motion = log.odometry_motion()
    odd = list(range(1, min(len(log), 2 * piece), 2))
    mcl = MonteCarloLocalization(
        None, sensor, MOTION, 5000, sensor_pose=log.sensor_pose, max_beams=None, rng=0
    )
    mcl.initialize(log.poses[odd[0]], np.diag([0.1, 0.1, 0.05]) ** 2)
    est, dead, used = [], [log.poses[odd[0]]], 0
    for i, k in enumerate(odd):
        if i > 0:
            step = sm.compose(motion[k - 1], motion[k])  # two scans' odometry
            mcl.predict(step)
            dead.append(sm.compose(dead[-1], step))
        f = sm.extract_features(log.scan(k)).landmarks()
        f = f[f[:, 2] == 1.0]
        if len(f):
            mcl.update(f)
            used += len(f)
        est.append(mcl.estimate()[0])
    ref = log.poses[odd]
    err = np.hypot(*(np.array(est)[:, :2] - ref[:, :2]).T)
    dr = np.hypot(*(np.array(dead)[:, :2] - ref[:, :2]).T)
    return {
        "landmarks": len(landmarks),
        "sigma_range": fit.sigma_range,
        "sigma_bearing": fit.sigma_bearing,
        "scans": len(odd),
        "corners_used": used,
        "rmse_m": float(np.sqrt(np.mean(err**2))),
        "median_m": float(np.median(err)),
        "max_m": float(err.max()),
        "dead_reckoning_rmse_m": float(np.sqrt(np.mean(dr**2))),
    }


def matching(path: Path, trials: int = 10) -> dict[str, Any]:
    log = sm.read_log(path)
    # 0.2 m cells: a wall one cell thick gives the correlation a peak as wide as the search's
    # step (at 0.1 m a grid pose 5 cm off the robot's misses its walls).
    grid = sm.build_map(log.select(slice(0, len(log), 2)), resolution=0.2).grid
    model = sm.MapMatchingModel(grid)
    hits, errors = 0, []
    rng = np.random.default_rng(0)
    picks = np.sort(rng.choice(np.arange(5, len(log)), trials, replace=False))
    for n, k in enumerate(picks):
        local = sm.LocalMap.from_scans(
            log.select(slice(k - 4, k + 1)), log.poses[k - 4 : k + 1], 0.2
        )
        found, _ = model.global_search(local, step=(0.2, 0.2, np.radians(5.0)))
        e = float(np.hypot(*(found[:2] - log.poses[k][:2])))
        errors.append(e)
        hits += e <= 0.3
        if n == 0:
            _matching_picture(grid, local, found, log.poses[k], k)
    return {
        "trials": trials,
        "found_within_0.3_m": hits,
        "median_error_m": float(np.median(errors)),
    }


def _matching_picture(grid, local, found, truth, k) -> None:
    fig, axes = plot.figure(1, 2, figsize=(11, 5))
    h, w = local.probability.shape
    axes[0].imshow(
        local.probability,
        origin="lower",
        cmap="Greys",
        vmin=0,
        vmax=1,
        extent=[
            local.origin[0],
            local.origin[0] + w * local.resolution,
            local.origin[1],
            local.origin[1] + h * local.resolution,
        ],
    )
    axes[0].set_title(f"local map of Intel scans {k - 4}-{k} (robot frame)")
    axes[1].imshow(
        grid.probability, origin="lower", cmap="Greys", vmin=0, vmax=1, extent=grid.extent
    )
    cells = local.cells()
    cells = cells[cells[:, 2] > 0.6]
    world = _at(found, cells[:, :2])
    axes[1].plot(*world.T, ".", ms=1.5, color="tab:red", label="local map's walls at the best pose")
    axes[1].plot(*truth[:2], "b+", ms=12, label="reference pose")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[1].set_title("its best match on the map of the even scans")
    plot.save(fig, IMG / "features-map-matching.png", dpi=110)


def report(r: dict[str, Any]) -> None:
    lines = [
        "# Scan features and map matching on real logs",
        "",
        f"Written by `python docs/features.py` on {r['machine']['cpu']}.",
        "",
    ]
    if "walls" in r:
        lines += [
            "## Lines lie on the map's walls",
            "",
            "Every scan's lines (default `FeatureParams`: split at 5 cm, at least 5 points and "
            "0.3 m) sampled at 11 points each, placed with the corrected poses, looked up in the "
            "distance transform (to the nearest occupied cell's centre, unknown cells not "
            "counted) of the 0.05 m map built from the same log.",
            "",
            "| log | scans | lines / corners / doors a scan | points | median (m) | 90 % (m) | "
            "within one cell |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, v in r["walls"].items():
            lines.append(
                f"| {name} | {v['scans']} | {v['lines_per_scan']:.1f} / {v['corners_per_scan']:.1f}"
                f" / {v['doors_per_scan']:.2f} | {v['points_checked']} | {v['median_m']:.3f} | "
                f"{v['p90_m']:.3f} | {v['within_one_cell']:.0%} |"
            )
        lines += ["", "![Intel features](img/features-intel.png)", ""]
    if "corners" in r:
        first = next(iter(r["corners"].values()))
        lines += [
            "## Localization with corner landmarks (FR079)",
            "",
            f"A map of {first['landmarks']} corners from the even scans (corners placed with the "
            "corrected poses, clustered within 0.25 m, seen at least 3 times); their noise fitted "
            f"on the even scans at the corrected poses: sigma_range {first['sigma_range']:.3f} m, "
            f"sigma_bearing {first['sigma_bearing']:.4f} rad. The particle filter (5,000 "
            "particles, from the first reference pose, FR079's learned odometry noise of "
            "docs/localization.md) runs on the first odd scans with the raw odometry; each "
            "corner scored by eq. 6.40 under its most likely landmark per particle, or as "
            "clutter. Scored against the corrected poses:",
            "",
            "| odd scans | corners used | RMSE (m) | median (m) | max (m) | "
            "dead reckoning RMSE (m) |",
            "|---|---|---|---|---|---|",
        ]
        for c in r["corners"].values():
            lines.append(
                f"| {c['scans']} | {c['corners_used']} | {c['rmse_m']:.2f} | {c['median_m']:.3f} "
                f"| {c['max_m']:.2f} | {c['dead_reckoning_rmse_m']:.2f} |"
            )
        lines += [
            "",
            "Corners alone are sparse (58 % of FR079's scans see one, 1 a scan on average): "
            "over the first few hundred scans they hold the filter to decimetres where dead "
            "reckoning drifts metres, but a stretch without corners lets the cloud spread until "
            "a corner is matched to the wrong landmark, and over 2,000 scans it is lost.",
            "",
        ]
    if "matching" in r:
        m = r["matching"]
        lines += [
            "## Map matching: global search (Intel)",
            "",
            "Local maps of 5 consecutive scans (0.2 m cells, the frame of the last, built with the "
            "corrected poses' relative motion) searched over the 0.2 m map of the even scans on a "
            "grid of 0.2 m and 5 deg (2,000 of the local map's cells, evenly spread): the best "
            "pose within 0.3 m of the reference in "
            f"{m['found_within_0.3_m']} of {m['trials']} random scans (median error "
            f"{m['median_error_m']:.2f} m).",
            "",
            "![map matching](img/features-map-matching.png)",
            "",
        ]
    (ROOT / "docs" / "features.md").write_text("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=["walls", "corners", "matching"])
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    r = json.loads(OUT.read_text()) if OUT.exists() else {}
    if not args.report_only:
        r["machine"] = machine()
        if args.part in (None, "walls"):
            r["walls"] = {n: walls(n, p) for n, p in LOGS.items() if p.exists()}
            print(r["walls"], flush=True)
        if args.part in (None, "corners"):
            r["corners"] = {str(n): corners(LOGS["FR079"], n) for n in (300, 600, 2000)}
            print(r["corners"], flush=True)
        if args.part in (None, "matching"):
            r["matching"] = matching(LOGS["Intel"])
            print(r["matching"], flush=True)
        OUT.write_text(json.dumps(r, indent=1))
    report(r)


if __name__ == "__main__":
    main()
