"""Real-data results of the likelihood field model and scan matching: writes
``docs/likelihood-field.md`` and its pictures.

Run from the repository root: ``python docs/likelihood_field.py [--pairs N]``. For the Intel log
(``data/``) and Freiburg 079 (``../shared/data``, when present):

- scan-to-scan on consecutive pairs against the corrected poses' relative motion, beside
  point-to-line ICP on the same pairs;
- the log simulated in its map (built from its corrected poses) at the corrected poses, with the
  learned beam model's noise and with that model at the laser's 1 cm, where the truth is exact:
  scan-to-scan (beside ICP and the Cramer-Rao bound) and scan-to-map;
- scan-to-map from a 0.3 m / 10 deg perturbation against the map of the even scans, on odd
  scans;
- laser odometry over the log, by Kuemmerle et al.'s relation error;
- the likelihood field of the map as a picture, and matched scans drawn over it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

import sensormodels as sm
from sensormodels import learning, matching, plot
from sensormodels.evaluation import matching as evaluation_matching
from sensormodels.evaluation.held_out import held_out_split

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, LOGS, ROOT, machine

#: What the numbers say (written from the run of 2026-12-15; re-read them after a new run).
FINDINGS = (ROOT / "docs" / "likelihood_field_findings.md").read_text()


#: The readings' noise when it is the sensor's rather than the map's: the SICK LMS's
#: specified range accuracy, about 1 cm.
SENSOR_SIGMA = 0.01


def simulated_log(log, grid, noise, rng):
    """The log with every scan replaced by one ray cast in ``grid`` at its corrected pose
    (exact caster) with readings drawn from ``noise``: the truth is then exact."""
    caster = sm.RayCaster(grid, "exact", max_range=log.range_max)
    z_star = caster.cast(log.poses, log.angles, log.sensor_pose)
    return dataclasses.replace(log, ranges=noise.sample(z_star, rng))


def cramer_rao(log, grid, sigma: float, scans: np.ndarray, rng) -> tuple[float, float]:
    """The median translation (m) and rotation (rad) error that the Cramer-Rao bound allows an
    unbiased scan-to-scan matcher at ``scans``: Fisher information J = sum g g^T / sigma^2 over
    the beams, g the derivative of the expected range by a robot-frame motion (central
    differences of the exact caster; beams whose range jumps at an edge left out), doubled for
    two noisy scans (covariance 2 J^-1), and the median of errors drawn from that Gaussian.
    Only the Gaussian hit part of the noise: short and random readings make it worse."""
    caster = sm.RayCaster(grid, "exact", max_range=log.range_max)
    step = np.array([0.002, 0.002, 0.0002])
    draws = []
    for k in scans:
        z = caster.cast(log.poses[k][None], log.angles, log.sensor_pose)[0]
        g = np.empty((len(z), 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = step[j]
            moved = sm.compose(log.poses[k], np.array([d, -d]))
            plus, minus = caster.cast(moved, log.angles, log.sensor_pose)
            g[:, j] = np.where(np.abs(plus - minus) < 0.05, (plus - minus) / (2 * step[j]), np.nan)
        ok = np.isfinite(g).all(axis=1) & (z < log.range_max)
        info = g[ok].T @ g[ok] / sigma**2
        draws.append(rng.multivariate_normal(np.zeros(3), 2 * np.linalg.inv(info), 500))
    e = np.concatenate(draws)
    return float(np.median(np.hypot(e[:, 0], e[:, 1]))), float(np.median(np.abs(e[:, 2])))


def simulated(log, grid, held, pairs: int, rng) -> list[dict]:
    """Scan-to-scan pairs and scan-to-map scans simulated in ``grid`` (the map of every scan)
    at the corrected poses, with the beam model learned on the log (held-out protocol) as the
    noise, and with that model at the sensor's sigma_hit; scan-to-scan beside the Cramer-Rao
    bound, scan-to-map on the map of the even simulated scans."""
    map_scans, fit_scans, _ = held_out_split(len(log))
    data = learning.beam_data(log, held, fit_scans)
    learned = sm.BeamParams.fit(data.z, data.z_exp, log.range_max).params
    chosen = np.linspace(1, len(log) - 1, pairs).round().astype(int)
    rows = []
    for label, noise in (
        ("learned", learned),
        ("learned, sigma_hit 1 cm", dataclasses.replace(learned, sigma_hit=SENSOR_SIGMA)),
    ):
        sim = simulated_log(log, grid, noise, rng)
        s2s = evaluation_matching.evaluate_scan_to_scan(sim, pairs=pairs)
        # Scan-to-map as on the real log, odd scans on the map of the even ones, that map built
        # from the simulated scans at their exact poses. The world moves half a cell against
        # the new grid: cast in a grid, every surface lies on a cell face, so on the same grid
        # each wall's occupied cells sit half a cell behind it and the field (distances to cell
        # centres) pulls the scan into the walls: Intel at 1 cm noise then lands 2.3 cm
        # (median) from its exact pose, 2.1 cm of it forward; half a cell across, 0.5 cm.
        # Real surfaces fall anywhere in their cells.
        half = grid.resolution / 2
        sim = dataclasses.replace(sim, poses=sim.poses + np.array([half, half, 0.0]))
        sim_map = sm.build_map(sim.select(map_scans), grid.resolution).grid
        odd = sim.select(np.arange(1, len(sim), 2))
        s2m = evaluation_matching.evaluate_scan_to_map(odd, sim_map, scans=pairs)
        bound = cramer_rao(log, grid, noise.sigma_hit, chosen, rng)
        rows.append({"noise": label, "model": noise, "s2s": s2s, "s2m": s2m, "bound": bound})
    return rows


def reference_noise(s2s: dict) -> tuple[float, float]:
    """Least-squares slopes of the matched forward motion on the reference's, and of the
    reference's on the matched. Noise in the regressor flattens a slope: where the first is
    the flatter, the reference carries more of the noise."""
    truth, found = s2s["reference_motion"][:, 0], s2s["found"][:, 0]
    return float(np.polyfit(truth, found, 1)[0]), float(np.polyfit(found, truth, 1)[0])


def pictures(name: str, log, grid) -> None:
    """The field (sigma 0.1 m) beside six scans matched to the map from perturbed starts."""
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, log.range_max, 1.0)
    )
    matcher = matching.ScanMatcher(
        sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.05, log.range_max))
    )
    rng = np.random.default_rng(1)
    matches = []
    for k in np.linspace(10, len(log) - 10, 6).astype(int):
        start = log.poses[k] + [*(0.3 * rng.standard_normal(2)), np.radians(10)]
        result = matcher.match(log.scan(k), start, log.sensor_pose)
        before, after = (
            sm.end_points(log.ranges[k], log.angles, pose, log.sensor_pose)[0]
            for pose in (start, result.pose)
        )
        matches.append((before, after, result.pose))
    plot.save_field_picture(model, IMG / f"field-{name.lower()}.png", matches)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=None, help="pairs per log (default all)")
    parser.add_argument(
        "--pictures-only",
        action="store_true",
        help="redraw the pictures and leave the tables (the full run takes about an hour)",
    )
    args = parser.parse_args()
    IMG.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    rows = []
    for name, path in LOGS.items():
        if not path.is_file():
            continue
        log = sm.read_log(path)
        full = sm.build_map(log, 0.05).grid
        map_scans, _, _ = held_out_split(len(log))
        held = sm.build_map(log.select(map_scans), 0.05).grid
        if args.pictures_only:
            pictures(name, log, held)
            continue
        s2s = evaluation_matching.evaluate_scan_to_scan(log, pairs=args.pairs, keep_poses=True)
        odd = log.select(np.arange(1, len(log), 2))
        s2m = evaluation_matching.evaluate_scan_to_map(odd, held, scans=300)
        odo = evaluation_matching.evaluate_odometry(
            log if args.pairs is None else log.select(slice(0, 300))
        )
        sim = simulated(log, full, held, 200, rng)
        pictures(name, log, held)
        rows.append((name, s2s, s2m, odo, sim))
        print(name, s2s["translation_error_m"], s2m["translation_error_m"], odo, flush=True)
    if args.pictures_only:
        return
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
        "The slopes regress the pairs' forward motion found by the matcher on the reference's "
        "and back: noise in the regressor flattens its slope, so a first slope flatter than the "
        "second says the reference carries more of the pairs' noise than the matcher.",
        "",
        "| log | pairs | median translation cm | median rotation deg | p95 translation cm "
        "| ICP median cm | ICP median deg | ms per pair | slope found on reference "
        "| slope reference on found |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s2s, _, _, _ in rows:
        t, r = s2s["translation_error_m"], s2s["rotation_error_rad"]
        lines.append(
            f"| {name} | {s2s['pairs']} | {t['median'] * cm:.2f} | {r['median'] * deg:.3f} | "
            f"{t['p95'] * cm:.2f} | {s2s['icp_translation_error_m']['median'] * cm:.2f} | "
            f"{s2s['icp_rotation_error_rad']['median'] * deg:.3f} | {s2s['ms_per_scan']:.1f} | "
            "{:.3f} | {:.3f} |".format(*reference_noise(s2s))
        )
    lines += [
        "",
        "## Simulated scans (exact truth)",
        "",
        "Every scan ray cast (exact caster) in the log's map of all scans at its corrected pose, "
        "readings drawn from the beam model learned on the log (held-out protocol), or from that "
        f"model with sigma_hit {SENSOR_SIGMA * 100:.0f} cm (the laser's own noise, without the "
        "map's share). Scan-to-scan on consecutive pairs from the raw odometry; scan-to-map as "
        "on the real log (odd scans from a 0.3 m / 10 deg perturbation on the map of the even "
        "ones), the map built from the simulated scans at their exact poses on a grid half a "
        "cell across from the one they were cast in (so that the walls run through cell centres "
        "rather than along cell faces). *Bound*: the "
        "median error the Cramer-Rao bound allows an unbiased scan-to-scan matcher with the "
        "Gaussian part of the noise alone (covariance twice the inverse Fisher information of "
        "one scan, from the ray-cast range derivatives).",
        "",
        "| log | noise | sigma_hit cm | pairs | scan-to-scan mm | deg | bound mm | bound deg "
        "| ICP mm | ICP deg | scan-to-map within 2 cm | scan-to-map median mm | scan-to-map from "
        "the exact pose, median mm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, _, _, _, sims in rows:
        for r in sims:
            a, m = r["s2s"], r["s2m"]
            lines.append(
                f"| {name} | {r['noise']} | {r['model'].sigma_hit * cm:.1f} | {a['pairs']} | "
                f"{a['translation_error_m']['median'] * 1000:.1f} | "
                f"{a['rotation_error_rad']['median'] * deg:.3f} | {r['bound'][0] * 1000:.1f} | "
                f"{r['bound'][1] * deg:.3f} | "
                f"{a['icp_translation_error_m']['median'] * 1000:.1f} | "
                f"{a['icp_rotation_error_rad']['median'] * deg:.3f} | "
                f"{m['converged_within_2cm']:.1%} | "
                f"{m['translation_error_m']['median'] * 1000:.1f} | "
                f"{m['from_reference_m']['median'] * 1000:.1f} |"
            )
    lines += [
        "",
        "## Scan-to-map from a 0.3 m / 10 deg perturbation",
        "",
        "Odd scans against the map of the even scans; a window of +-0.5 m / +-20 deg. Each scan is "
        "also matched from its reference pose unperturbed: how far from the reference that match "
        "lands (the map's and the reference's own disagreement), and how many perturbed matches "
        "land within 2 cm of it (the basin of convergence).",
        "",
        "| log | scans | median translation cm | median rotation deg | within 2 cm | from the "
        "reference: median cm | within 2 cm of the match from the reference | ms per scan |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, _, s2m, _, _ in rows:
        lines.append(
            f"| {name} | {s2m['scans']} | {s2m['translation_error_m']['median'] * cm:.2f} | "
            f"{s2m['rotation_error_rad']['median'] * deg:.3f} | "
            f"{s2m['converged_within_2cm']:.1%} | {s2m['from_reference_m']['median'] * cm:.2f} | "
            f"{s2m['agrees_with_from_reference_2cm']:.1%} | {s2m['ms_per_scan']:.1f} |"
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
