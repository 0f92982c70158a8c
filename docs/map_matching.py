"""Global localization on FR079 with map matching as the sensor model, beside the likelihood
field: writes ``docs/map-matching.md`` and ``.json``.

Run from the repository root: ``python docs/map_matching.py [--seeds N] [--model mm|lf]``
(``--report-only`` rewrites the .md). The odd scans of the corrected FR079 log (2,396), driven
by their raw odometry (each step the odometry between consecutive odd scans), from a global start
(10,000 particles over the free cells, KLD-adaptive with at least 3,000, annealed to keep 30 %
effective, no relocalization for either model), scored against the corrected poses:

- map matching ([PR] eq. 6.34): local maps of the last 5 odd scans at 0.2 m against the 0.2 m
  map of the even scans, 500 of the local map's known cells, tempering 10;
- likelihood field: the project's tracking preset on the 0.05 m map of the even scans, with the
  global-start filter settings and FR079's alpha3 4.0 (docs/localization.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm
from sensormodels.evaluation.localization import run_localization
from sensormodels.evaluation.map_matching import run_map_matching
from sensormodels.io.amcl import read_amcl, settings_for
from sensormodels.localization import KLDSampling
from sensormodels.presets import GLOBAL_KLD, GLOBAL_START

sys.path.insert(0, str(Path(__file__).parent))
from _logs import LOGS, ROOT, machine

OUT = ROOT / "docs" / "map-matching.json"
MOTION = {**GLOBAL_START, "alpha3": 4.0}


def odd_scans(log: sm.ScanLog) -> sm.ScanLog:
    """The odd scans, each one's odometry starting at the previous odd scan's."""
    odd = log.select(slice(1, None, 2))
    start = np.vstack([np.full((1, 3), np.nan), odd.odometry_end[:-1]])
    return replace(odd, odometry_start=start)


def run(model: str, seed: int) -> dict[str, Any]:
    log = sm.read_log(LOGS["FR079"])
    odd = odd_scans(log)
    even = log.select(slice(0, None, 2))
    kld = KLDSampling(**GLOBAL_KLD)
    t = time.perf_counter()
    if model == "mm":
        grid = sm.build_map(even, 0.2).grid
        motion = sm.OdometryMotionModel(*(MOTION[f"alpha{k}"] for k in range(1, 5)))
        info, _ = run_map_matching(
            odd, grid, motion, rng=seed, resolution=0.2, tempering=10.0, kld=kld
        )
    else:
        grid = sm.build_map(even, 0.05).grid
        settings = settings_for(read_amcl("sensormodels-defaults", log.range_max).laser, MOTION)
        info, _ = run_localization(odd, grid, settings, 10_000, True, seed, kld=kld, min_ess=0.3)
    info = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in info.items()}
    return {"model": model, "seed": seed, "s": time.perf_counter() - t, **info}


def _median(rows: list[dict], key: str) -> float:
    return float(np.median([r[key] for r in rows])) if rows else float("nan")


def report(rows: list[dict]) -> None:
    names = {"mm": "map matching (eq. 6.34)", "lf": "likelihood field"}
    lines = [
        "# Global localization on FR079: map matching beside the likelihood field",
        "",
        f"`python docs/map_matching.py` on {machine()['cpu']}. "
        + __doc__.split("\n\n")[1].replace("\n", " "),
        "",
        "| model | seeds | reached within | converged | median first within (scan) | "
        "median share within after | median RMSE after first within (cm) | s a run |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in ("mm", "lf"):
        rs = [r for r in rows if r["model"] == m]
        if not rs:
            continue
        reached = [r for r in rs if r["first_within_at_scan"] is not None]
        lines.append(
            f"| {names[m]} | {len(rs)} | {len(reached)} | "
            f"{sum(bool(r['converged']) for r in rs)} | "
            f"{_median(reached, 'first_within_at_scan'):.0f} | "
            f"{_median(reached, 'within_after_first'):.1%} | "
            f"{100 * _median(reached, 'rmse_after_first_m'):.1f} | "
            f"{np.median([r['s'] for r in rs]):.0f} |"
        )
    lines += [
        "",
        "*Within*: 0.2 m and 0.1 rad of the corrected pose; *converged*: within and staying "
        "within to the end (for map matching only over the last 60-90 scans: the definition "
        "is met late, not early). Map matching's tempering (10) and its 0.2 m cells were "
        "chosen on seed 0's first 600 odd scans (tempering 1, 10, 30, 50; cells 0.05 / 0.1 / "
        "0.2 m): at 1 the correlation's likelihood is too flat to gather the particles "
        "(never within), and at 0.05-0.1 m a wall one cell thick correlates with the map only "
        "where the local map lands on it to the cell (at the reference pose rho was "
        "-0.3 to 0.65 over five scans).",
        "",
        "Reading. Both find the robot within the first 15 odd scans. The likelihood field then "
        "stays within 99.7-99.9 % of the run, at 4.5-21 cm RMSE; map matching stays within "
        "74-83 %, and between it loses the robot by metres (RMSE after first within 0.85-2.6 "
        "m) and finds it again. Eq. 6.34 scores a pose by one number for the whole local map, "
        "a correlation that changes little between a right pose and one a cell off (it has no "
        "sensor noise in it), so the filter's weights separate hypotheses weakly; and the local "
        "map of five odd scans is drawn with the raw odometry, whose drift over those ten scans "
        "(FR079 reverses without reporting it) smears it. The likelihood field scores each beam "
        "with a noise model of its own. Map matching's use here is the coarse global search "
        "and a second opinion, not tracking.",
        "",
        "Per seed:",
        "",
        "| model | seed | first within | share within after | "
        "RMSE after first (cm) | converged at |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        share = "-" if r["within_after_first"] is None else f"{r['within_after_first']:.1%}"
        rmse = "-" if r["rmse_after_first_m"] is None else f"{100 * r['rmse_after_first_m']:.1f}"
        lines.append(
            f"| {names[r['model']]} | {r['seed']} | {r['first_within_at_scan']} | {share} "
            f"| {rmse} | {r['converged_at_scan']} |"
        )
    (ROOT / "docs" / "map-matching.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--model", choices=["mm", "lf"])
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    rows = json.loads(OUT.read_text()) if OUT.exists() else []
    if not args.report_only:
        for m in [args.model] if args.model else ["mm", "lf"]:
            rows = [r for r in rows if r["model"] != m]
            for seed in range(args.seeds):
                rows.append(run(m, seed))
                print(rows[-1], flush=True)
                OUT.write_text(json.dumps(rows, indent=1))
    report(rows)


if __name__ == "__main__":
    main()
