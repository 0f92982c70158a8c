"""Global Monte Carlo localization on the corrected logs: writes ``docs/localization.md``.

Run from the repository root: ``python docs/localization.py [--seeds N]``. For each corrected log
(Intel from ``data/``, Freiburg 079 from ``../shared/data`` when present): the map from the even
scans (:func:`sensormodels.evaluation.held_out.held_out_split`), the beam model learned by EM on
scans 1 mod 4 (ray casting by exact marching), then for each seed a global start (10,000 particles
spread over the free cells, KLD-adaptive) along the whole log from its raw odometry, scored against
the corrected poses the filter never sees. Two settings side by side: the learned beam model with
the project's filter settings, and nav2_amcl's defaults for every parameter
(:data:`sensormodels.presets.NAV2`), on the same filter: KLD sampling, updates annealed to keep 30 %
of the particles effective, half the particles redrawn where the fit stays below what the model
gives at right poses (:class:`sensormodels.localization.Relocalization`), the heaviest cluster's
mean refined by scan matching (:func:`sensormodels.matching.refiner`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from sensormodels import learning
from sensormodels.evaluation.held_out import held_out_split
from sensormodels.evaluation.localization import fit_threshold, run_localization
from sensormodels.io.amcl import read_amcl, settings_for
from sensormodels.io.log import read_log
from sensormodels.localization import KLDSampling, Relocalization
from sensormodels.mapping import build_map
from sensormodels.models.beam import BeamParams
from sensormodels.presets import GLOBAL_KLD, GLOBAL_START, NAV2

sys.path.insert(0, str(Path(__file__).parent))
from _logs import LOGS, ROOT, machine

#: The project's filter settings for a global start. FR079's odometry never reports reversing
#: (0 of its 4,790 steps go back more than 3 cm; the corrected poses do in 168), so its
#: translation noise is twice the step (alpha3 = 4) to take the robot backwards too.
LEARNED_FILTER = GLOBAL_START
PER_LOG = {"Intel": {}, "FR079": {"alpha3": 4.0}}
#: KLD sampling per setting: the project's for the learned row, nav2's (500 particles at least)
#: for its own.
KLD = {"learned": KLDSampling(**GLOBAL_KLD), "nav2 defaults": KLDSampling()}


def learned_beam(log, grid, fit_scans) -> BeamParams:
    data = learning.beam_data(log, grid, fit_scans)
    return BeamParams.fit(data.z, data.z_exp, log.range_max).params


def runs(name: str, path: Path, seeds: int) -> list[dict]:
    log = read_log(path)
    map_scans, fit_scans, _ = held_out_split(len(log))
    grid = build_map(log.select(map_scans), 0.05).grid
    beam = learned_beam(log, grid, fit_scans)
    settings = {
        "learned": settings_for(beam, LEARNED_FILTER | PER_LOG[name]),
        "nav2 defaults": read_amcl("nav2-defaults", log.range_max, "beam"),
    }
    rows = []
    for label, chosen in settings.items():
        # Relocalize where the fit stays below the 1st percentile of the fit at the reference
        # poses of the scans the beam model was learned on.
        threshold = fit_threshold(log.select(fit_scans), grid, chosen, 0.01)
        for seed in range(seeds):
            t0 = time.perf_counter()
            info, _ = run_localization(
                log,
                grid,
                chosen,
                10_000,
                True,
                seed,
                kld=KLD[label],
                min_ess=0.3,
                relocalize=Relocalization(threshold),
            )
            row = {
                "log": name,
                "settings": label,
                "seed": seed,
                "threshold": threshold,
                "s": time.perf_counter() - t0,
            }
            info = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in info.items()}
            rows.append(row | info)
            print(row | info, flush=True)
    learned = {k: v for k, v in vars(beam).items() if k not in ("core", "max_range", "z_small")}
    rows.append({"log": name, "beam": learned, "scans": len(log)})
    return rows


def cm(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def report(rows: list[dict], seeds: int) -> str:
    lines = [
        "# Global Monte Carlo localization on the corrected logs",
        "",
        f"`python docs/localization.py --seeds {seeds}` ({time.strftime('%Y-%m-%d')}; "
        f"{machine()}). Map from the even scans; beam model learned by EM on scans 1 mod 4; "
        "10,000 particles spread over the free cells, KLD-adaptive (nav2's pf_err 0.05, pf_z 0.99; "
        "at least 3,000 particles for the learned settings, nav2's 500 for its own); updates "
        "annealed to keep 30 % of the particles effective; half the particles "
        "redrawn over the free cells where the median fit of 10 scans (best particle's "
        "log-likelihood per beam) is below the 1st percentile of the fit at the reference poses of "
        "the scans the model was learned on; the whole log from its raw odometry; the estimate is "
        "the heaviest cluster's mean under the scan's full posterior, refined by scan matching; "
        "scored "
        "against the corrected poses. *Within* = 0.2 m and 0.1 rad of the reference. *Converged* "
        "(the issue's definition) = within and staying within to the end of the log.",
        "",
    ]
    for r in rows:
        if "beam" in r:
            learned = ", ".join(f"{k} {v:.3g}" for k, v in r["beam"].items())
            lines.append(f"- {r['log']} ({r['scans']} scans): learned {learned}")
    lines += [
        "- learned settings: "
        + ", ".join(f"{k} {v}" for k, v in LEARNED_FILTER.items())
        + "; FR079: alpha3 4.0 (its odometry never reports reversing)",
        "- nav2 defaults: " + ", ".join(f"{k} {v}" for k, v in NAV2.items()),
        "",
        "| log | settings | reached within | converged | median first within (scan) | median share "
        "within after | median RMSE after first within (cm) | RMSE after first within <= 5 cm "
        "| median RMSE once converged (cm) | s a run |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    runs_ = [r for r in rows if "seed" in r]
    for key in dict.fromkeys((r["log"], r["settings"]) for r in runs_):
        group = [r for r in runs_ if (r["log"], r["settings"]) == key]
        first = [r["first_within_at_scan"] for r in group if r["first_within_at_scan"] is not None]
        share = [r["within_after_first"] for r in group if r["within_after_first"] is not None]
        after = [r["rmse_after_first_m"] for r in group if r["rmse_after_first_m"] is not None]
        good = [r["rmse_m"] for r in group if r["converged"]]
        lines.append(
            f"| {key[0]} | {key[1]} | {len(first)} of {len(group)} | {len(good)} of {len(group)} | "
            f"{np.median(first) if first else '-'} | "
            f"{f'{np.median(share):.1%}' if share else '-'} | "
            f"{cm(float(np.median(after)) if after else None)} | "
            f"{sum(a <= 0.05 for a in after)} of {len(group)} | "
            f"{cm(float(np.median(good)) if good else None)} | "
            f"{np.median([r['s'] for r in group]):.0f} |"
        )
    lines += [
        "",
        "Reading the table. With the learned settings every seed on both logs converges in the",
        "issue's sense (within 0.2 m and 0.1 rad, and within to the end), RMSE once converged",
        "3.2-4.6 cm on Intel and 4.1 cm on FR079. *Converged at* is set by single scans that end",
        "a streak. Intel 761 and 894 (and 821 on two runs) lie in corridors the robot crosses",
        "at 1 m between scans: at 761 and 894 the scan's own posterior (seed 5) has peaks",
        "0.4-0.9 m apart along the corridor, and for that scan the estimate takes the wrong one.",
        "FR079 4088-4089 are the reference's: its heading turns by +0.13 rad and back by",
        "-0.14 rad over those two scans while the odometry turns by less than 0.01 rad, and",
        "scan-to-map started at the reference pose there moves 0.6 m away; the estimate follows",
        "the odometry (seed 1: 0.13 rad off the reference) and every run, learned or nav2, is",
        "off at 4088. FR079's RMSE once converged thus covers scans 4090-4790 only; the RMSE after",
        "first within covers the rest of the log at the same level (4.2-4.3 cm; seed 9 10 cm).",
        "nav2's defaults on the same filter find the robot as early, but sit 11-24 cm off it on",
        "Intel (sigma_hit 0.2 m, z_rand 0.5, alpha 0.2, 60 untempered beams), and on FR079",
        "lose it for 8-22 % of the log, 31-103 relocalizations bringing it back (the learned",
        "model: 1-17, seed 4 117 before it first found the robot at scan 1410). A run with",
        "at least 3,000 particles takes 36 s on Intel and 168 s on FR079.",
        "",
        "Per seed:",
        "",
        "| log | settings | seed | first within | share within after "
        "| RMSE after first (cm) | converged at | RMSE once converged (cm) | relocalized |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs_:
        share = r["within_after_first"]
        lines.append(
            f"| {r['log']} | {r['settings']} | {r['seed']} | {r['first_within_at_scan']} | "
            f"{'-' if share is None else f'{share:.1%}'} | {cm(r['rmse_after_first_m'])} | "
            f"{r['converged_at_scan']} | {cm(r['rmse_m'])} | {r.get('relocalized', '-')} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--report-only", action="store_true", help="rewrite the .md from the last run's .json"
    )
    args = parser.parse_args()
    saved = ROOT / "docs" / "localization.json"
    if args.report_only:
        rows = json.loads(saved.read_text())
    else:
        rows = []
        for name, path in LOGS.items():
            if path.is_file():
                rows += runs(name, path, args.seeds)
            else:
                print(f"{name}: {path} absent, skipped")
        saved.write_text(json.dumps(rows, indent=1))
    seeds = max((r["seed"] for r in rows if "seed" in r), default=-1) + 1
    (ROOT / "docs" / "localization.md").write_text(report(rows, seeds))


if __name__ == "__main__":
    main()
