"""Landmarks on real logs: writes ``docs/landmarks.md``, ``docs/landmarks.json`` and pictures.

Run from the repository root: ``python docs/landmarks.py [--seeds N] [--part plaza|mrclam|
samples]`` (``--report-only`` rewrites the .md from the .json). Three parts:

- CMU Plaza1 (embedded in ``data/``): the range-only particle filter with the noise learned from
  the log alone, its RMSE against the ground truth over the whole run for several seeds, dead
  reckoning beside it, and the filter with the noise fitted on the ground truth (the oracle);
- UTIAS MRCLAM Dataset 1 (``../shared/data/landmarks``): the map audit, the noise fitted without
  poses on each robot and on both, and each robot's NIS under the other's noise;
- the book's figure: poses sampled ([PR] Table 6.5) from one and from two range-bearing features.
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
from sensormodels.evaluation.landmarks import evaluate_mrclam, evaluate_plaza
from sensormodels.io.landmarks import read_mrclam, read_plaza
from sensormodels.models.landmark_epochs import disagreeing_landmarks

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, ROOT, SHARED, machine

PLAZA = ROOT / "data" / "landmarks" / "plaza" / "Plaza1_.mat"
MRCLAM = SHARED / "landmarks" / "utias-mrclam-dataset1"
OUT = ROOT / "docs" / "landmarks.json"


def plaza(seeds: int) -> dict[str, Any]:
    runs = []
    for seed in range(seeds):
        t = time.perf_counter()
        r = evaluate_plaza(PLAZA, seed=seed)
        traj = r.pop("trajectories")
        r["seconds"] = time.perf_counter() - t
        runs.append({"seed": seed, **r})
        print(
            f"plaza seed {seed}: rmse {r['rmse_m']:.3f} m, dead reckoning "
            f"{r['dead_reckoning_rmse_m']:.3f} m, {r['seconds']:.0f} s",
            flush=True,
        )
        if seed == 0:
            _plaza_picture(traj)
    return {"runs": runs}


def _plaza_picture(traj: dict[str, np.ndarray]) -> None:
    log = read_plaza(PLAZA)
    fig, ax = plot.figure(figsize=(6.5, 7))
    truth, dead, est = traj["truth"], traj["dead_reckoning"], traj["filter"]
    ax.plot(truth[:, 1], truth[:, 2], "k-", lw=1.2, label="ground truth")
    ax.plot(dead[:, 0], dead[:, 1], "-", color="tab:orange", lw=0.8, label="dead reckoning")
    ax.plot(est[:, 0], est[:, 1], "-", color="tab:blue", lw=0.8, label="particle filter")
    ax.plot(*log.landmarks.xy.T, "r^", ms=9, label="UWB beacons")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("CMU Plaza1: range-only localization, noise learned from the log")
    plot.save(fig, IMG / "landmarks-plaza.png", dpi=110)


def mrclam() -> dict[str, Any]:
    if not MRCLAM.exists():
        print(f"{MRCLAM} absent: MRCLAM part skipped")
        return {}
    result = evaluate_mrclam(MRCLAM)
    # The audit's two landmarks, exchanged on the map: do the robots then agree with it?
    log = read_mrclam(MRCLAM, 1)
    ids = [int(i) for i in log.landmarks.ids]
    xy = log.landmarks.xy.copy()
    a, b = (ids.index(i) for i in result["disagreeing_landmarks"][:2])
    xy[[a, b]] = xy[[b, a]]
    swapped = sm.LandmarkMap.from_arrays(xy, ids=ids)
    result["disagreeing_after_exchange"] = [
        ids[k] for k in disagreeing_landmarks(swapped, log.features, log.epochs())
    ]
    print("mrclam:", {k: v for k, v in result.items() if k != "robots"}, flush=True)
    return result


def samples() -> dict[str, Any]:
    """Table 6.5's samples from one and from two features, drawn as the book draws them."""
    lm = sm.LandmarkMap.from_arrays([[0.0, 0.0], [4.0, 3.0]])
    model = sm.LandmarkParams(0.15, 0.05).bind(lm)
    truth = np.array([[2.5, -1.5, 1.2]])
    f = model.sample(truth, rng=1)[0]
    one = model.sample_poses(f[0], 400, rng=2)
    two = model.sample_poses(f, 400, rng=3)
    fig, axes = plot.figure(1, 2, figsize=(10, 5))
    for ax, poses, title in ((axes[0], one, "one feature"), (axes[1], two, "two features")):
        ax.quiver(
            poses[:, 0],
            poses[:, 1],
            np.cos(poses[:, 2]),
            np.sin(poses[:, 2]),
            angles="xy",
            scale=30,
            width=0.003,
            color="tab:blue",
            alpha=0.6,
        )
        ax.plot(*lm.xy.T, "r^", ms=10)
        ax.plot(*truth[0, :2], "ko", ms=6)
        ax.set_aspect("equal")
        ax.set_xlim(-4, 6)
        ax.set_ylim(-5, 5)
        ax.set_title(f"poses sampled from {title} ([PR] Table 6.5)")
    plot.save(fig, IMG / "landmarks-pose-samples.png", dpi=110)
    near = np.hypot(*(two[:, :2] - truth[0, :2]).T)
    return {"two_features_median_distance_m": float(np.median(near))}


def _plaza_md(p: dict[str, Any]) -> list[str]:
    runs = p["runs"]
    lines = [
        "## CMU Plaza1: range-only localization against ground truth",
        "",
        "`sensormodels landmarks eval plaza data/landmarks/plaza/Plaza1_.mat --seed S --json` "
        f"(one run ~{np.median([r['seconds'] for r in runs]):.0f} s). The filter starts from the "
        "log's first pose (dead reckoning too) with 1 m, 1 m, 0.3 rad of spread and learns from "
        "the log alone, by maximum marginal likelihood: the range's scale, its sigma and the "
        "rotation and translation noise of the odometry model, starting from eq. 6.40 with a "
        "1 m sigma and nav2's alphas (0.2). The ground truth only scores it. RMSE of the "
        f"position at every one of the {runs[0]['steps']} odometry steps of the run, "
        f"{runs[0]['ranges']} ranges to 4 beacons.",
        "",
        "| seed | filter RMSE (m) | dead reckoning RMSE (m) | oracle noise RMSE (m) | "
        "learned range scale | learned sigma_range (m) | learned alphas |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        a = ", ".join(f"{v:.2g}" for v in r["learned"]["alphas"])
        lines.append(
            f"| {r['seed']} | {r['rmse_m']:.3f} | {r['dead_reckoning_rmse_m']:.3f} | "
            f"{r['oracle_rmse_m']:.3f} | {r['learned']['range_scale']:.4f} | "
            f"{r['learned']['sigma_range']:.3f} | {a} |"
        )
    o = runs[0]["oracle"]
    lines += [
        "",
        f"The ground truth's own fit (the oracle): range = {o['range_scale']:.4f} x distance + "
        f"{o['range_bias']:.3f} m, sigma {o['sigma_range']:.3f} m. The beacons read 7 % long: "
        "eq. 6.40 without the scale (the start of the search) gives metres of error. The "
        "reader sorts the ranges by time (the file holds two runs out of order) and turns each "
        "dead-reckoning increment before travelling (1.90 m RMS against 1.97 m the other way).",
        "",
        "![Plaza1](img/landmarks-plaza.png)",
        "",
    ]
    return lines


def _mrclam_md(m: dict[str, Any]) -> list[str]:
    if not m:
        return ["## UTIAS MRCLAM Dataset 1", "", "Not run: the dataset was absent.", ""]
    lines = [
        "## UTIAS MRCLAM Dataset 1: noise without poses, and its consistency",
        "",
        "`sensormodels landmarks eval mrclam ../shared/data/landmarks/utias-mrclam-dataset1 "
        "--json`. This copy has no robot ground truth, and dead reckoning drifts by metres "
        "within a minute, so neither gives poses to fit the noise at. Two or more landmarks "
        "seen in one image fix the pose with 2K - 3 degrees of freedom to spare; the sigmas "
        "are variance components of those residuals (`sensormodels.models.landmark_epochs`), "
        "and the NIS of each epoch is chi-square with 2K - 3 degrees of freedom where the "
        "model is right.",
        "",
        f"The audit: landmarks {m['disagreeing_landmarks']} disagree with the map (their "
        "measured distances to the landmarks seen with them are not the map's); exchanged on "
        f"the map, the disagreement left is {m['disagreeing_after_exchange'] or 'none'}: in "
        "this copy the two landmarks' ground-truth rows (or their barcodes) are swapped. "
        "Epochs with them are left out.",
        "",
        f"Pooled fit over both robots ({m['epochs']} epochs, {m['gross_epochs']} gross errors "
        f"left out): **sigma_range {m['sigma_range']:.3f} m, sigma_bearing "
        f"{m['sigma_bearing']:.4f} rad** ({np.degrees(m['sigma_bearing']):.2f} deg).",
        "",
        "| robot | own sigma_range (m) | own sigma_bearing (rad) | epochs | NIS per dof under "
        "the other robot's noise | within 50 % | 90 % | 95 % | 99 % |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r, v in m["robots"].items():
        q = v["within_quantile"]
        lines.append(
            f"| {r} | {v['sigma_range']:.3f} | {v['sigma_bearing']:.4f} | {v['epochs']} | "
            f"{v['nis_per_dof']:.2f} | {q['0.5']:.2f} | {q['0.9']:.2f} | {q['0.95']:.2f} | "
            f"{q['0.99']:.2f} |"
        )
    lines += [
        "",
        f"nis_mean {m['nis_mean']:.2f} (1 for a consistent model). A consistent model puts "
        "0.50 / 0.90 / 0.95 / 0.99 of the epochs within those quantiles. Robot 2 is noisier "
        "than robot 1, so robot 1's sigmas make robot 2 look inconsistent (NIS per dof above "
        "1, too few within the quantiles) and robot 2's make robot 1 look too good: one sigma "
        "per sensor, as eq. 6.40 has it, does not fit both robots' cameras.",
        "",
    ]
    return lines


def report(result: dict[str, Any]) -> None:
    lines = [
        "# Landmarks on real data",
        "",
        f"Written by `python docs/landmarks.py` on {result['machine']['cpu']} "
        f"({result['machine']['cores']} cores).",
        "",
    ]
    if "plaza" in result:
        lines += _plaza_md(result["plaza"])
    lines += _mrclam_md(result.get("mrclam", {}))
    lines += [
        "## Pose samples from features",
        "",
        "[PR] Table 6.5 from one range-bearing feature (the circle of poses, each facing the "
        "landmark at the measured bearing) and from two (importance resampling by the second: "
        f"median {result['samples']['two_features_median_distance_m']:.2f} m from the true "
        "pose, black).",
        "",
        "![pose samples](img/landmarks-pose-samples.png)",
        "",
    ]
    (ROOT / "docs" / "landmarks.md").write_text("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--part", choices=["plaza", "mrclam", "samples"])
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    result = json.loads(OUT.read_text()) if OUT.exists() else {}
    if not args.report_only:
        result["machine"] = machine()
        if args.part in (None, "samples"):
            result["samples"] = samples()
        if args.part in (None, "mrclam"):
            result["mrclam"] = mrclam()
        if args.part in (None, "plaza"):
            result["plaza"] = plaza(args.seeds)
        OUT.write_text(json.dumps(result, indent=1))
    report(result)


if __name__ == "__main__":
    main()
