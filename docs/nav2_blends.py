"""Can one nav2 file both track and find the robot? The tune likelihood_field file of FR079
blended with nav2's defaults, its laser and its alphas each by its own amount, in nav2 mode on
the held-out half. Writes ``docs/nav2_blends.md`` and ``docs/nav2_blends.json``.

Run from the repository root: ``python docs/nav2_blends.py [--seeds N] [--log FR079]``
(``--report-only`` rewrites the .md). The halves, the map and the tune file as in
``docs/nav2.py`` (tune on the first half's scans and odometry alone, its laser translated into
nav2's ``likelihood_field``); each cell ``laser t, alphas s`` is ``t * learned + (1 - t) *
nav2's default`` for each laser number and ``s * learned + (1 - s) * nav2's default`` for each
alpha; ``N`` tracking and ``N`` global starts each, as ``docs/nav2.py`` runs them.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sensormodels.evaluation.nav2_mode import run_nav2
from sensormodels.nav2.sharpness import blended, blended_alphas
from sensormodels.tuning import tune

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT, machine
from nav2 import halves, tune_laser

OUT = ROOT / "docs" / "nav2_blends.json"
SHARES = (0.0, 0.25, 0.5, 0.75, 0.9, 1.0)


READING = [
    "Reading (FR079, 10 seeds, measured 2026-12-17): the two halves of the file do different "
    "things. The alphas carry the tracking: with nav2's own laser (row 0) the RMSE falls from "
    "107 cm (nav2's 0.2) to 24 cm at s = 0.75, and every row is at 21-24 cm at s = 0.75 and "
    "0.9; the learned laser gains at most 4 cm there. The learned laser's share costs global "
    "starts: at s = 0.75, 10/10 with nav2's laser, 8-9/10 with a quarter to three quarters of "
    "the learned one, 7/10 at 0.9, 6/10 with all of it; and the learned alphas alone (s = 1) "
    "lose most global starts whatever the laser (1-5/10): a cloud that narrow stays where the "
    "first scans put it. The translated laser (sigma_hit at its 5 mm bound, z_rand 1e-4) is far "
    "sharper than tracking needs. The cells that meet both targets lie off the diagonal (nav2's "
    "laser, or a quarter of the learned one, with alphas at s = 0.5-0.75), where the "
    "sharpness check of 2026-12-17 blended laser and alphas by one share; the check of "
    "sensormodels.nav2.sharpness now chooses the two shares apart, by tracking along the "
    "recording (docs/nav2.md has what it chose).",
]


def cells(name: str, seeds: int) -> list[dict[str, Any]]:
    learn, held, grid = halves(name)
    tuning = tune(replace(learn, poses=None, pose_kind=None), grid, "likelihood_field")
    laser, alphas = tune_laser(tuning, grid, "likelihood_field"), tuning.motion.document()
    rows = []
    for t in SHARES:
        for s in SHARES:
            doc = blended(laser, t).document() | blended_alphas(alphas, s)
            row: dict[str, Any] = {"log": name, "laser": t, "alphas": s, "doc": doc}
            for start in ("tracking", "global"):
                runs = [
                    run_nav2(held, grid, doc, rng=k, global_start=start == "global")[0]
                    for k in range(seeds)
                ]
                rmse = [r["rmse_after_first_m"] for r in runs if r["rmse_after_first_m"]]
                row[start] = {
                    "converged": sum(r["converged"] for r in runs),
                    "seeds": seeds,
                    "within": float(np.median([r["within_after_first"] or 0.0 for r in runs])),
                    "rmse_m": float(np.median(rmse)) if rmse else None,
                }
            rows.append(row)
            print(name, t, s, row["tracking"], row["global"], flush=True)
    return rows


def _cell(c: dict[str, Any]) -> str:
    cm = "-" if c["rmse_m"] is None else f"{100 * c['rmse_m']:.1f}"
    return f"{c['converged']}/{c['seeds']}, {cm}"


def report(rows: list[dict[str, Any]]) -> None:
    name, seeds = rows[0]["log"], rows[0]["global"]["seeds"]
    defaults = next(r for r in rows if r["laser"] == 0 and r["alphas"] == 0)
    target = 0.7 * defaults["tracking"]["rmse_m"]
    lines = [
        "# One nav2 file for tracking and for global starts?",
        "",
        f"`python docs/nav2_blends.py --seeds {seeds} --log {name}` (machine: "
        f"{machine()['cpu']}, {machine()['cores']} cores). The tune likelihood_field file of "
        f"{name}'s first half, its laser blended with nav2's defaults by `t` (rows) and its "
        "alphas by `s` (columns), in nav2 mode on the second half (docs/nav2.md's protocol). "
        "Per cell, from tracking starts: seeds converged, median RMSE from the first within "
        "(cm); then the same from global starts. Row t = 0, column s = 0 is nav2's default file.",
        "",
        "| laser t \\ alphas s | " + " | ".join(f"{s:g}" for s in SHARES) + " |",
        "|---|" + "---|" * len(SHARES),
    ]
    for t in SHARES:
        line = [r for r in rows if r["laser"] == t]
        both = [f"{_cell(r['tracking'])}; {_cell(r['global'])}" for r in line]
        lines.append(f"| {t:g} | " + " | ".join(both) + " |")
    met = [
        r
        for r in rows
        if r["global"]["converged"] >= defaults["global"]["converged"]
        and r["tracking"]["rmse_m"] is not None
        and r["tracking"]["rmse_m"] <= target
        and (r["laser"], r["alphas"]) != (0.0, 0.0)
    ]
    lines += [
        "",
        f"nav2's defaults: global starts {_cell(defaults['global'])}; tracking "
        f"{_cell(defaults['tracking'])}. Cells that converge from as many global starts and "
        f"track at least 30 % better (RMSE <= {100 * target:.1f} cm): "
        + (", ".join(f"t {r['laser']:g} / s {r['alphas']:g}" for r in met) or "none")
        + ".",
    ]
    lines += ["", *READING]
    (ROOT / "docs" / "nav2_blends.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--log", default="FR079")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    if args.report_only:
        rows = json.loads(OUT.read_text())
    else:
        rows = cells(args.log, args.seeds)
        OUT.write_text(json.dumps(rows, indent=1))
    report(rows)


if __name__ == "__main__":
    main()
