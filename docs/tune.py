"""``sensormodels tune`` on the raw Intel bag, against what ``fit`` learns from the corrected
trajectory: writes ``docs/tune.md`` and ``docs/tune.json``.

Run from the repository root: ``python docs/tune.py`` (needs ``../shared/data``). The bag
(``bags/intel-odom-original.bag.tar.xz``: scans and raw odometry, 13,631 scans, max range 20 m)
and its map (``maps/intel-benchmark.yaml``), as a Nav2 user has them. The reference: the
corrected (GMapping) trajectory of ``bags/intel-odom-corrected.bag.tar.xz`` at the raw bag's scan
stamps, aligned to the map by the rigid transform that best carries it onto 40 of its scans
matched to the map (the trajectory sits in a frame turned by about 1 degree from the map's,
0.1-0.4 m off at the lab's far end). ``fit`` learns the same models from the same scans at the
reference poses (the laser model on every other scan, the alphas on nav2's steps); ``tune``
learns them from the scans and the odometry alone, from a global start.

``python docs/tune.py --seeds`` adds, from the json, the corrected log's tune over seeds as the
test runs it, beside fit at the corrected poses and at them matched to the map.
"""

from __future__ import annotations

import json
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import sensormodels as sm
from sensormodels import learning
from sensormodels.evaluation.relations import (
    on_raw,
    read_relations,
    score_relations,
)
from sensormodels.io.ros_odometry import at_stamps
from sensormodels.learning import update_scans
from sensormodels.matching import ScanMatcher, refined, refiner
from sensormodels.models.motion_odometry import OdometryMotionModel
from sensormodels.scan import key_to_raw
from sensormodels.tuning import log_likelihood_per_beam, nav2_steps, tune

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT, SHARED, machine

OUT = ROOT / "docs" / "tune.json"


def bag(name: str, tmp: Path) -> Path:
    with tarfile.open(SHARED / "bags" / f"{name}.bag.tar.xz") as tar:
        tar.extractall(tmp / name, filter="data")
    return next((tmp / name).glob("*.bag"))


def corrected_track(path: Path, raw: sm.ScanLog) -> np.ndarray:
    """The corrected bag's /odom (13,667 poses) as (stamp, x, y, yaw) on the raw bag's clock:
    its stamps start at the log's 32.9 s, the raw bag's at the epoch; the offset is the one that
    puts the corrected bag's first scan on the raw scan with the same readings."""
    from rosbags.highlevel import AnyReader

    from sensormodels.io.ros_odometry import odometry_pose

    with AnyReader([path]) as reader:
        odom = [c for c in reader.connections if c.topic == "/odom"]
        track = np.array(
            [odometry_pose(reader.deserialize(r, c.msgtype)) for c, _, r in reader.messages(odom)]
        )
    first = sm.read_log(path).select([0])
    same = np.abs(np.minimum(raw.ranges, 20) - np.minimum(first.ranges[0], 20)).max(axis=1)
    track[:, 0] += raw.stamps[int(np.argmin(same))] - first.stamps[0]
    return track


def aligned_reference(raw: sm.ScanLog, track: np.ndarray, grid: sm.OccupancyGrid):
    """The corrected trajectory at ``raw``'s stamps, carried onto the map (2D Kabsch on the
    positions of 40 scans matched to it; the heading turned by the same angle)."""
    poses = at_stamps(track, raw.stamps)
    field = sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.05, 20.0, 1.0))
    matcher = ScanMatcher(field)
    picks = [k for k in np.linspace(0, len(raw) - 1, 40).astype(int) if np.isfinite(poses[k]).all()]
    found = np.array(
        [matcher.match(raw.scan(k), poses[k], raw.sensor_pose, 0.6, 0.1).pose for k in picks]
    )
    a, b = poses[picks, :2], found[:, :2]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    rot = (u @ vt).T
    turn = float(np.arctan2(rot[1, 0], rot[0, 0]))
    out = poses.copy()
    out[:, :2] = (poses[:, :2] - ca) @ rot.T + cb
    out[:, 2] = sm.wrap_angle(poses[:, 2] + turn)
    residual = np.hypot(*((a - ca) @ rot.T + cb - b).T)
    return out, {
        "turn_deg": float(np.degrees(turn)),
        "residual_median_m": float(np.median(residual)),
    }


def fit_reference(raw: sm.ScanLog, poses: np.ndarray, grid: sm.OccupancyGrid, kind: str):
    """The laser model (every other nav2 step) and the alphas (nav2's steps, as ``fit`` learns
    them) at the reference ``poses``, one per scan of ``raw``."""
    steps = nav2_steps(raw)
    index = update_scans(raw)
    ref = replace(steps, poses=poses[index], pose_kind="corrected")
    ok = np.flatnonzero(np.isfinite(ref.poses).all(axis=1))[0::2]
    laser = learning.fit_laser(ref, grid, kind, ok).params
    motion = learning.fit_motion(raw, poses)[0].params
    return laser, motion


NAMES = ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short")


def numbers(laser, motion) -> dict[str, float]:
    out = {k: float(getattr(laser, k)) for k in NAMES if hasattr(laser, k)}
    return out | motion.document()


def matched(raw: sm.ScanLog, poses: np.ndarray, grid: sm.OccupancyGrid) -> np.ndarray:
    """``poses`` with those of nav2's steps moved to the map's mode by the matcher tune refines
    its poses with: where the reference is off its map, what tune can at best recover."""
    out, matcher = poses.copy(), refiner(grid, raw.range_max)
    for k in update_scans(raw):
        if np.isfinite(poses[k]).all():
            out[k] = refined(matcher, raw.scan(int(k)), poses[k], raw.sensor_pose)
    return out


def held_out(laser, raw: sm.ScanLog, poses: np.ndarray, grid: sm.OccupancyGrid) -> float:
    """``laser``'s log-likelihood per beam on the odd steps at the reference poses (fit learns
    on the even ones)."""
    index = update_scans(raw)
    ref = replace(nav2_steps(raw), poses=poses[index], pose_kind="corrected")
    odd = np.flatnonzero(np.isfinite(ref.poses).all(axis=1))[1::2]
    return log_likelihood_per_beam(laser, ref, grid, odd)


@dataclass(frozen=True)
class Keyed:
    """The benchmark's relations and the raw log they key to, with the raw scan of each scan of
    the log compared (identity for the raw bag)."""

    raw: sm.ScanLog
    keys: np.ndarray
    relations: object


def keyed(log: sm.ScanLog) -> Keyed:
    """The Intel relations keyed to ``log`` through the raw benchmark log (a corrected log's
    scans by their readings, the raw bag's by its stamps, which are the raw log's)."""
    raw = sm.read_log(SHARED / "slam-benchmark" / "intel.clf.gz")
    relations = read_relations(SHARED / "slam-benchmark" / "intel.relations")
    keys = np.arange(len(log)) if len(log) == len(raw) else key_to_raw(log, raw)
    return Keyed(raw, keys, relations)


def relation_errors(variants: dict[str, np.ndarray], keyed: Keyed) -> dict[str, dict]:
    """Each trajectory of ``variants`` (one pose a scan of the log, NaN where it has none)
    scored by the relations whose two scans it has: count, median translation (m) and
    rotation (rad) errors."""
    out = {}
    for label, poses in variants.items():
        trajectory = on_raw(poses, keyed.keys, keyed.raw)
        s = score_relations(keyed.raw, trajectory, keyed.relations)
        out[label] = {
            "relations": s["relations"],
            "translation_median_m": s["translation_error_m"]["median"],
            "translation_squared_mean": s["translation_error_m"]["squared_mean"],
            "rotation_median_rad": s["rotation_error_rad"]["median"],
        }
    return out


def pose_accuracy(log, reference, on_map, tuning, keyed: Keyed) -> dict[str, dict]:
    """How far the reference, the reference matched to the map and tune's poses are from the
    benchmark's ground truth, on the steps tune learned at (its confident ones; the same
    relations for all three), and the reference on all its scans."""
    index = tuning.scans[tuning.confident]
    tuned = np.full((len(log), 3), np.nan)
    tuned[index] = tuning.tracked.poses[tuning.confident]
    only = np.isnan(tuned).any(axis=1)
    at_steps = {"reference": reference.copy(), "reference matched": on_map.copy(), "tune": tuned}
    for poses in at_steps.values():
        poses[only] = np.nan
    return relation_errors(at_steps | {"reference, all scans": reference}, keyed)


def compare(log: sm.ScanLog, reference: np.ndarray, grid: sm.OccupancyGrid, keyed: Keyed) -> dict:
    """fit at ``reference`` and at it matched to the map, against tune on ``log`` with its poses
    removed, per laser model; the poses' accuracy by the benchmark's relations."""
    blind = replace(log, poses=None, pose_kind=None)
    on_map = matched(log, reference, grid)
    out = {}
    for kind in ("beam", "likelihood_field"):
        laser, motion = fit_reference(log, reference, grid, kind)
        laser_m, motion_m = fit_reference(log, on_map, grid, kind)
        t = time.perf_counter()
        tuning = tune(blind, grid, kind)
        out[kind] = {
            "fit": numbers(laser, motion),
            "fit, matched": numbers(laser_m, motion_m),
            "tune": numbers(tuning.laser, tuning.motion),
            "held_out": {
                "fit": held_out(laser, log, reference, grid),
                "tune": held_out(tuning.laser, log, reference, grid),
            },
            "rounds": [
                numbers(r.laser, r.motion)
                | {"held_out": r.held_out_log_likelihood_per_beam, "tracked": r.tracked_share}
                for r in tuning.rounds
            ],
            "seconds": time.perf_counter() - t,
            "pose_accuracy": pose_accuracy(log, reference, on_map, tuning, keyed),
        }
        print(kind, out[kind]["fit"], out[kind]["tune"], out[kind]["held_out"], flush=True)
    return out


#: Seeds of the test's run over the corrected log (``--seeds``).
SEEDS = 4


def seeds(log: sm.ScanLog, grid: sm.OccupancyGrid) -> dict:
    """tune on ``log`` with its poses removed, as ``tests/test_tuning.py`` runs it (from the
    first reference pose, 3 rounds), once a seed, against fit at the reference and at it
    matched to the map: how much of tune's distance from fit is the reference's own."""
    blind = replace(log, poses=None, pose_kind=None)
    on_map = matched(log, log.poses, grid)
    out = {}
    for kind in ("beam", "likelihood_field"):
        runs = []
        for seed in range(SEEDS):
            got = tune(blind, grid, kind, initial_pose=log.poses[0], rounds=3, rng=seed)
            runs.append(numbers(got.laser, got.motion))
            print(kind, seed, runs[-1], flush=True)
        out[kind] = {
            "fit": numbers(*fit_reference(log, log.poses, grid, kind)),
            "fit, matched": numbers(*fit_reference(log, on_map, grid, kind)),
            "tune": runs,
        }
    out["bootstrap"] = bootstrap(log, on_map)
    return out


def bootstrap(log: sm.ScanLog, poses: np.ndarray, draws: int = 200) -> dict[str, float]:
    """How well the log itself determines each alpha: the relative standard deviation of fit's
    alphas at ``poses`` over ``draws`` resamplings of nav2's steps (with replacement)."""
    start, end, motion = learning.motion_steps(log)
    rng = np.random.default_rng(0)
    values = []
    for _ in range(draws):
        k = rng.integers(0, len(start), len(start))
        fit = OdometryMotionModel.fit(poses[start[k]], poses[end[k]], motion[k])[0]
        values.append(list(fit.params.document().values()))
    table = np.array(values)
    sd = table.std(axis=0) / table.mean(axis=0)
    return {f"alpha{k + 1}": float(v) for k, v in enumerate(sd)} | {"steps": len(start)}


def main() -> None:
    if "--report-only" in sys.argv:
        report(json.loads(OUT.read_text()))
        return
    if "--seeds" in sys.argv:
        results = json.loads(OUT.read_text())
        carmen = sm.read_log(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
        results["seeds"] = seeds(carmen, sm.build_map(carmen, 0.05).grid)
        OUT.write_text(json.dumps(results, indent=1))
        report(results)
        return
    results: dict = {"machine": machine()}
    carmen = sm.read_log(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
    own = sm.build_map(carmen, 0.05).grid
    results["corrected log"] = compare(carmen, carmen.poses, own, keyed(carmen))
    OUT.write_text(json.dumps(results, indent=1))
    grid = sm.OccupancyGrid.from_yaml(SHARED / "maps" / "intel-benchmark.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        raw = sm.read_log(bag("intel-odom-original", Path(tmp)))
        track = corrected_track(bag("intel-odom-corrected", Path(tmp)), raw)
    reference, results["alignment"] = aligned_reference(raw, track, grid)
    results["raw bag"] = compare(raw, reference, grid, keyed(raw))
    OUT.write_text(json.dumps(results, indent=1))
    report(results)


CASES = {
    "corrected log": (
        "## The corrected Intel log (data/), its poses removed\n\n"
        "910 scans about 1 m apart, max range 81.83 m, on the map built from the log itself. "
        "fit: at the corrected poses; tune: the scans and the raw odometry alone, a global "
        "start."
    ),
    "raw bag": (
        "## The raw Intel bag and the benchmark map, as a Nav2 user has them\n\n"
        "13,631 scans, max range 20 m, on `maps/intel-benchmark.yaml`. fit: at the corrected "
        "trajectory carried onto the map (turned by {turn:.2f} deg; the 40 scans matched to "
        "the map sit a median {residual:.1f} cm from it after the turn, so these reference "
        "poses are a few cm off the map: the reference, not tune, limits this comparison); "
        "tune: the scans and the raw odometry, a global start."
    ),
}


def difference(key: str, got: float, value: float) -> str:
    """Weights absolute, the rest relative."""
    if key.startswith("z_"):
        return f"{got - value:+.4f}"
    return f"{100 * (got / value - 1):+.1f} %"


def report(results) -> None:
    lines = [
        "# tune: learning without ground-truth poses",
        "",
        f"`python docs/tune.py` (machine: {results['machine']['cpu']}, "
        f"{results['machine']['cores']} cores). Protocol in the script's notes. Differences: "
        "weights absolute, the rest relative.",
        "",
    ]
    a = results.get("alignment", {"turn_deg": 0.0, "residual_median_m": 0.0})
    for case, text in CASES.items():
        if case not in results:
            continue
        turn, residual = a["turn_deg"], 100 * a["residual_median_m"]
        lines += [text.format(turn=turn, residual=residual), ""]
        for kind, r in results[case].items():
            lines += [
                f"### {kind}",
                "",
                f"tune: {len(r['rounds'])} round(s) in {r['seconds']:.0f} s.",
                "",
            ]
            h = r["held_out"]
            lines += [
                f"Held out (the odd steps at the reference poses), log-likelihood per beam: fit "
                f"{h['fit']:.4f}, tune {h['tune']:.4f} ({h['tune'] - h['fit']:+.4f}).",
                "",
                "| number | fit (reference poses) | tune (no poses) | difference | fit, reference "
                "matched to the map | tune's difference from it |",
                "|---|---|---|---|---|---|",
            ]
            for key, value in r["fit"].items():
                got, on_map = r["tune"][key], r["fit, matched"][key]
                lines.append(
                    f"| {key} | {value:.4g} | {got:.4g} | {difference(key, got, value)} | "
                    f"{on_map:.4g} | {difference(key, got, on_map)} |"
                )
            lines += ["", "| round | " + " | ".join(r["rounds"][0]) + " |"]
            lines.append("|---" * (len(r["rounds"][0]) + 1) + "|")
            for i, row in enumerate(r["rounds"], start=1):
                lines.append(f"| {i} | " + " | ".join(f"{v:.4g}" for v in row.values()) + " |")
            lines.append("")
        lines += accuracy_lines(results[case])
    if "seeds" in results:
        lines += seed_lines(results["seeds"])
    (ROOT / "docs" / "tune.md").write_text("\n".join(lines) + "\n")


def spread(key: str, values: list[float], value: float) -> str:
    """The range of ``values``' differences from ``value`` (:func:`difference`)."""
    low, high = min(values), max(values)
    a, b = difference(key, low, value), difference(key, high, value)
    return a if a == b else f"{a} .. {b}"


def seed_lines(runs: dict) -> list[str]:
    """The seeds' table (``--seeds``)."""
    lines = [
        "## Over seeds: how much of the distance from fit is the reference's own",
        "",
        f"`python docs/tune.py --seeds`: the corrected Intel log, its poses removed, tune as "
        f"`tests/test_tuning.py` runs it (from the first reference pose, 3 rounds), seeds 0-"
        f"{SEEDS - 1}. fit at the corrected poses, and fit at the same poses each matched to "
        "the map by the matcher tune refines its own poses with (the reference's pose errors "
        "taken out; the benchmark's relations put the corrected poses at 3.1 cm median, the "
        "matched ones at 1.5 cm and tune's at 1.4 cm, table above). The must-show's tolerance: "
        "weights 0.02, sigma_hit 10 %, alphas 25 %.",
        "",
    ]
    for kind, r in runs.items():
        if kind == "bootstrap":
            continue
        lines += [
            f"### {kind}",
            "",
            "| number | fit | fit, matched | the reference's own error (fit - matched) | "
            "tune - fit, over the seeds | tune - matched, over the seeds |",
            "|---|---|---|---|---|---|",
        ]
        for key, value in r["fit"].items():
            on_map, got = r["fit, matched"][key], [t[key] for t in r["tune"]]
            lines.append(
                f"| {key} | {value:.4g} | {on_map:.4g} | {difference(key, value, on_map)} | "
                f"{spread(key, got, value)} | {spread(key, got, on_map)} |"
            )
        lines.append("")
    b = runs["bootstrap"]
    tuned = [
        (r["fit, matched"]["alpha1"], t["alpha1"])
        for k, r in runs.items()
        if k != "bootstrap"
        for t in r["tune"]
    ]
    within = sum(abs(got / value - 1) <= 0.25 for value, got in tuned)
    sds = ", ".join(f"{k} {100 * v:.0f} %" for k, v in b.items() if k.startswith("alpha"))
    lines += [
        f"How well the log determines the alphas: fit at the matched poses over 200 "
        f"resamplings of its {b['steps']} nav2 steps, relative standard deviation {sds}. "
        "alpha1 (a turn's noise from turning) is the least determined: 25 % is about one "
        "standard deviation of what this log says of it; "
        f"{within} of tune's {len(tuned)} runs (both models) are within it of fit's at the "
        "matched poses.",
        "",
    ]
    return lines


def accuracy_lines(case: dict) -> list[str]:
    """The table of the poses' errors by the benchmark's relations."""
    rows = {}
    for kind, r in case.items():
        acc = r["pose_accuracy"]
        rows["reference, all its scans"] = acc["reference, all scans"]
        for label in ("reference", "reference matched"):
            rows[f"{label}, at {kind} tune's steps"] = acc[label]
        rows[f"tune ({kind})"] = acc["tune"]
    lines = [
        "### The poses against the benchmark's ground truth",
        "",
        "The relation error (Kümmerle et al. 2009; `slam-benchmark/intel.relations`, keyed "
        "through the raw log) of the reference poses fit learns at, of the same matched to the "
        "map, and of the poses tune learned at, on the relations whose two scans tune learned "
        "at (its confident steps).",
        "",
        "| poses | relations | translation median (cm) | squared mean (cm^2) | rotation median "
        "(deg) |",
        "|---|---|---|---|---|",
    ]
    for label, a in rows.items():
        lines.append(
            f"| {label} | {a['relations']} | {100 * a['translation_median_m']:.2f} | "
            f"{1e4 * a['translation_squared_mean']:.2f} | "
            f"{np.degrees(a['rotation_median_rad']):.3f} |"
        )
    return [*lines, ""]


if __name__ == "__main__":
    main()
