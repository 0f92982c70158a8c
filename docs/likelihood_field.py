"""Real-data results of the likelihood field model and scan matching: writes
``docs/likelihood-field.md`` and its pictures.

Run from the repository root: ``python docs/likelihood_field.py [--pairs N]``. For the Intel log
(``data/``) and Freiburg 079 (``../shared/data``, when present):

- scan-to-scan on consecutive pairs against the corrected poses' relative motion, beside
  point-to-line ICP on the same pairs;
- scan-to-scan on pairs simulated in the log's map (built from its corrected poses) at known
  poses with the learned beam model's noise, where the truth is exact;
- scan-to-map from a 0.3 m / 10 deg perturbation against the map of the even scans, on odd
  scans;
- laser odometry over the log, by Kuemmerle et al.'s relation error;
- the likelihood field of the map as a picture, and matched scans drawn over it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import sensormodels as sm
from sensormodels import learning, matching
from sensormodels.plot import plot_map

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, LOGS, ROOT, machine

#: What the numbers say (written from the run of 2026-12-12; re-read them after a new run).
FINDINGS = (ROOT / "docs" / "likelihood_field_findings.md").read_text()


def simulated(log, grid, pairs: int, rng) -> dict:
    """Scan pairs simulated in ``grid`` at the log's consecutive corrected poses, with the beam
    model learned on the log (held-out protocol) as noise: the truth is the poses' motion."""
    _, fit_scans, _ = learning.held_out_split(len(log))
    data = learning.beam_data(log, grid, fit_scans)
    noise = sm.BeamModel.fit(data.z, data.z_exp, log.range_max).model
    caster = sm.RayCaster(grid, "exact", max_range=log.range_max)
    chosen = np.linspace(1, len(log) - 1, pairs).round().astype(int)
    motion = log.odometry_motion()
    found, truth = [], []
    for k in chosen:
        scans = []
        for pose in (log.poses[k - 1], log.poses[k]):
            z_star = caster.cast(pose[None], log.angles, log.sensor_pose)[0]
            z = noise.sample(z_star, rng)
            scans.append(
                sm.LaserScan.from_angles(
                    np.where(z >= log.range_max, np.inf, z),
                    log.angles,
                    range_min=0.0,
                    range_max=log.range_max,
                )
            )
        motion = sm.relative(log.poses[k - 1], log.poses[k])
        guess = matching.odometry_guess(motion, k)
        found.append(matching.match_scans(scans[0], scans[1], guess, log.sensor_pose).pose)
        truth.append(motion)
    err = sm.relative(np.array(truth), np.array(found))
    return {
        "translation": float(np.median(np.hypot(err[:, 0], err[:, 1]))),
        "rotation": float(np.median(np.abs(err[:, 2]))),
        "pairs": len(chosen),
        "noise": noise,
    }


def pictures(name: str, log, grid) -> None:
    model = sm.LikelihoodFieldModel(grid, 0.9, 0.1, 0.1, log.range_max, 1.0)
    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5))
    axes[0].imshow(np.exp(model.field), origin="lower", cmap="gray_r", extent=grid.extent)
    axes[0].set_title(f"{name}: likelihood field p(z | x, m) of an end point (sigma 0.1 m)")
    plot_map(grid, ax=axes[1])
    matcher = matching.ScanMatcher(sm.LikelihoodFieldModel(grid, 0.9, 0.1, 0.05, log.range_max))
    rng = np.random.default_rng(1)
    for k in np.linspace(10, len(log) - 10, 6).astype(int):
        start = log.poses[k] + [*(0.3 * rng.standard_normal(2)), np.radians(10)]
        result = matcher.match(log.scan(k), start, log.sensor_pose)
        for pose, style in ((start, "r."), (result.pose, "g.")):
            pts = sm.end_points(log.ranges[k], log.angles, pose, log.sensor_pose)[0]
            axes[1].plot(pts[:, 0], pts[:, 1], style, ms=1.5)
    axes[1].set_title("scan-to-map: scans at their perturbed start (red) and matched (green)")
    fig.tight_layout()
    fig.savefig(IMG / f"field-{name.lower()}.png", dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=None, help="pairs per log (default all)")
    args = parser.parse_args()
    IMG.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    rows = []
    for name, path in LOGS.items():
        if not path.is_file():
            continue
        log = sm.read_log(path)
        full = sm.build_map(log, 0.05).grid
        map_scans, _, _ = learning.held_out_split(len(log))
        held = sm.build_map(log.select(map_scans), 0.05).grid
        s2s = matching.evaluate_scan_to_scan(log, pairs=args.pairs)
        odd = log.select(np.arange(1, len(log), 2))
        s2m = matching.evaluate_scan_to_map(odd, held, scans=300)
        odo = matching.evaluate_odometry(log if args.pairs is None else log.select(slice(0, 300)))
        sim = simulated(log, full, 200, rng)
        pictures(name, log, held)
        rows.append((name, s2s, s2m, odo, sim))
        print(name, s2s, s2m, odo, {k: v for k, v in sim.items() if k != "noise"})
    cm, deg = 100.0, 180.0 / np.pi
    lines = [
        "# Likelihood field and scan matching on real logs",
        "",
        f"Generated by `python docs/likelihood_field.py` (machine: {machine()['cpu']}, "
        f"{machine()['cores']} cores). Matcher defaults: scan-to-scan on a 0.02 m local grid of "
        "the reference scan's joined end points, sigma_hit 0.03 m, window +-0.3 m / +-15 deg "
        "around the raw odometry motion; scan-to-map on the 0.05 m map, sigma_hit 0.05 m. "
        "Correlative search with branch and bound, then Gauss-Newton.",
        "",
        "## Scan-to-scan, consecutive pairs, against the corrected poses",
        "",
        "| log | pairs | median translation cm | median rotation deg | p95 translation cm "
        "| ICP median cm | ICP median deg | ms per pair |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, s2s, _, _, _ in rows:
        t, r = s2s["translation_error_m"], s2s["rotation_error_rad"]
        lines.append(
            f"| {name} | {s2s['pairs']} | {t['median'] * cm:.2f} | {r['median'] * deg:.3f} | "
            f"{t['p95'] * cm:.2f} | {s2s['icp_translation_error_m']['median'] * cm:.2f} | "
            f"{s2s['icp_rotation_error_rad']['median'] * deg:.3f} | {s2s['ms_per_scan']:.1f} |"
        )
    lines += [
        "",
        "## Scan-to-scan on simulated pairs (exact truth)",
        "",
        "Pairs ray cast in the log's map at consecutive corrected poses, readings drawn from the "
        "beam model learned on the log (held-out protocol), matched from the raw odometry.",
        "",
        "| log | pairs | median translation mm | median rotation deg |",
        "|---|---|---|---|",
    ]
    for name, _, _, _, sim in rows:
        lines.append(
            f"| {name} | {sim['pairs']} | {sim['translation'] * 1000:.1f} | "
            f"{sim['rotation'] * deg:.3f} |"
        )
    lines += [
        "",
        "## Scan-to-map from a 0.3 m / 10 deg perturbation",
        "",
        "Odd scans against the map of the even scans; a window of +-0.5 m / +-20 deg.",
        "",
        "| log | scans | median translation cm | median rotation deg | within 2 cm | ms per scan |",
        "|---|---|---|---|---|---|",
    ]
    for name, _, s2m, _, _ in rows:
        lines.append(
            f"| {name} | {s2m['scans']} | {s2m['translation_error_m']['median'] * cm:.2f} | "
            f"{s2m['rotation_error_rad']['median'] * deg:.3f} | "
            f"{s2m['converged_within_2cm']:.1%} | {s2m['ms_per_scan']:.1f} |"
        )
    lines += [
        "",
        "## Laser odometry (sequential scan-to-scan), relation error (Kuemmerle et al. 2009)",
        "",
        "| log | scans | RMS translation, 1 apart, cm | RMS rotation, 1 apart, deg "
        "| RMS translation, 10 apart, cm | RMS rotation, 10 apart, deg |",
        "|---|---|---|---|---|---|",
    ]
    for name, _, _, odo, _ in rows:
        a, b = odo["relation_error_1"], odo["relation_error_10"]
        lines.append(
            f"| {name} | {odo['scans']} | {a['translation_rms_m'] * cm:.2f} | "
            f"{a['rotation_rms_rad'] * deg:.3f} | {b['translation_rms_m'] * cm:.2f} | "
            f"{b['rotation_rms_rad'] * deg:.3f} |"
        )
    lines += ["", FINDINGS.rstrip()]
    for name, *_ in rows:
        lines += ["", f"![{name}](img/field-{name.lower()}.png)"]
    (ROOT / "docs" / "likelihood-field.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
