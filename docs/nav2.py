"""nav2 files under nav2's own scoring: the filter in nav2 mode on held-out halves of the
corrected logs, with nav2's default file against the files ``fit`` writes. Writes
``docs/nav2.md`` and ``docs/nav2.json``.

Run from the repository root: ``python docs/nav2.py [--seeds N]`` (``--report-only`` rewrites
the .md). For each corrected log (Intel from ``data/``, FR079 from ``../shared/data``): the map
from the even scans (0.05 m, as a map_server map would be given); everything learned on the
first half of the log (the laser model by EM on its odd scans, the odometry's alphas on its nav2
steps, the translation into nav2's numbers on its odd scans); the filter in nav2 mode
(:mod:`sensormodels.evaluation.nav2_mode`) on the second half, from a tracking start (nav2's
initial covariance around the first reference pose) and from a global start (2,000 particles
over the free cells), ``N`` seeds each. The ``tune`` files are learned from the first half's
scans and odometry alone (``sensormodels.tuning.tune``, a global start, its poses removed).
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm
from sensormodels import learning, presets
from sensormodels.evaluation.nav2_mode import run_nav2
from sensormodels.nav2 import Nav2Laser, ranking_set, translate
from sensormodels.nav2.export import copied, faithfulness, learned_log_likelihood
from sensormodels.nav2.sharpness import choose_sharpness
from sensormodels.tuning import Tuning, tune

sys.path.insert(0, str(Path(__file__).parent))
from _logs import LOGS, ROOT, machine

OUT = ROOT / "docs" / "nav2.json"


@dataclass(frozen=True)
class Learned:
    """What a log's first half teaches: the halves and the map, each nav2 model's learned laser
    model (field or beam, fitted on the first half's odd scans) with its translation, and the
    alphas."""

    learn: sm.ScanLog
    held: sm.ScanLog
    grid: sm.OccupancyGrid
    lasers: dict[str, tuple[Any, Nav2Laser]]
    alphas: dict[str, float]


def halves(name: str) -> tuple[sm.ScanLog, sm.ScanLog, sm.OccupancyGrid]:
    """Log ``name``'s first half (learned on), second half (held out) and the map of its even
    scans."""
    log = sm.read_log(LOGS[name])
    n = len(log)
    grid = sm.build_map(log.select(np.arange(0, n, 2)), 0.05).grid
    return log.select(np.arange(0, n // 2)), log.select(np.arange(n // 2, n)), grid


@functools.cache
def learned(name: str) -> Learned:
    """:class:`Learned` of log ``name``, once for the runs and the rankings."""
    learn, held, grid = halves(name)
    odd = np.arange(1, len(learn), 2)
    field = learning.fit_laser(learn, grid, "likelihood_field", odd).params
    beam = learning.fit_laser(learn, grid, "beam", odd).params
    lasers = {}
    for kind, model in (
        ("likelihood_field_prob", field),
        ("likelihood_field", field),
        ("beam", beam),
    ):
        ranking = ranking_set(learn, grid, odd, kind, rng=1)
        lasers[kind] = (model, translate(model, ranking, kind).laser)
    motion, _ = learning.fit_motion(learn)
    return Learned(learn, held, grid, lasers, motion.params.document())


def files(fit: Learned) -> dict[str, dict[str, Any]]:
    """The parameter documents compared: nav2's defaults (empty: nav2's own), the learned alphas
    alone, the fit files of each nav2 model (translated), with one copy for contrast, and the
    tune files."""
    alphas = fit.alphas
    out: dict[str, dict[str, Any]] = {"nav2 defaults": {}, "nav2 defaults, learned alphas": alphas}
    for kind, (_, laser) in fit.lasers.items():
        out[f"fit: {kind}"] = laser.document() | alphas
    field = fit.lasers["likelihood_field_prob"][0]
    out["fit: likelihood_field_prob, copied"] = (
        copied(field, "likelihood_field_prob").document() | alphas
    )
    return out | tuned(fit.learn, fit.grid)


def tuned(learn: sm.ScanLog, grid: sm.OccupancyGrid) -> dict[str, dict[str, Any]]:
    """The files ``tune`` writes from the first half's scans and odometry alone (its poses
    removed; a global start), for each nav2 model, blended with nav2's defaults as its tracking
    along the first half chose (:mod:`sensormodels.nav2.sharpness`), and the translated laser
    with the learned alphas as they are."""
    out = {}
    for kind, nav2_kinds in (
        ("likelihood_field", ("likelihood_field", "likelihood_field_prob")),
        ("beam", ("beam",)),
    ):
        tuning = tune(replace(learn, poses=None, pose_kind=None), grid, kind)
        alphas = tuning.motion.document()
        for nav2_kind in nav2_kinds:
            laser = tune_laser(tuning, grid, nav2_kind)
            sharp = choose_sharpness(laser, alphas, tuning.tracked, grid, tuning.confident)
            print("sharpness", nav2_kind, sharp.document(), flush=True)
            shares = f"laser {sharp.laser_share:g}, alphas {sharp.alphas_share:g}"
            out[f"tune: {nav2_kind} ({shares})"] = sharp.laser.document() | sharp.alphas
            if (sharp.laser_share, sharp.alphas_share) != (1.0, 1.0):
                out[f"tune: {nav2_kind}, translated"] = laser.document() | alphas
    return out


def tune_laser(tuning: Tuning, grid: sm.OccupancyGrid, nav2_kind: str) -> Nav2Laser:
    """The translation of ``tuning``'s laser into nav2's ``nav2_kind``, on its confident
    steps."""
    ranking = ranking_set(tuning.tracked, grid, np.flatnonzero(tuning.confident), nav2_kind, rng=1)
    return translate(tuning.laser, ranking, nav2_kind).laser


def rankings(name: str) -> list[dict[str, Any]]:
    """How nav2's default file, the copied and the translated fit rank the reference pose among
    20 poses 5 cm / 0.03 rad around it, on the second half's even scans (learned on the first
    half's odd scans)."""
    fit = learned(name)
    held = fit.held
    rows = []
    for kind, (model, laser) in fit.lasers.items():
        test = ranking_set(held, fit.grid, np.arange(0, len(held), 2), kind, rng=2)
        ll = learned_log_likelihood(model, test)
        defaults = Nav2Laser.from_document(presets.NAV2, kind)
        for label, f in (
            ("nav2 defaults", defaults),
            ("copied", copied(model, kind)),
            ("translated", laser),
        ):
            rows.append({"log": name, "model": kind, "file": label} | faithfulness(f, test, ll))
    return rows


def runs(name: str, seeds: int) -> list[dict[str, Any]]:
    fit = learned(name)
    held, grid = fit.held, fit.grid
    rows = []
    for label, doc in files(fit).items():
        for global_start in (False, True):
            for seed in range(seeds):
                t = time.perf_counter()
                info, _ = run_nav2(held, grid, doc, rng=seed, global_start=global_start)
                seconds = time.perf_counter() - t
                rows.append(
                    info
                    | {"log": name, "file": label, "doc": doc, "seed": seed}
                    | {"start": "global" if global_start else "tracking"}
                    | {"ms_per_update": 1e3 * seconds / info["updates"]}
                )
                print(name, label, rows[-1]["start"], seed, info["within_after_first"], flush=True)
    return rows


def _runs(rows: list[dict[str, Any]], log: str, label: str, start: str) -> list[dict[str, Any]]:
    """The seeds' runs of one file on one log from one kind of start."""
    return [r for r in rows if (r["log"], r["file"], r["start"]) == (log, label, start)]


def _summary(runs: list[dict[str, Any]]) -> tuple[int, float | None]:
    """Seeds converged and the median RMSE from the first within (m; None if none was)."""
    rmse = [r["rmse_after_first_m"] for r in runs if r["rmse_after_first_m"] is not None]
    return sum(r["converged"] for r in runs), float(np.median(rmse)) if rmse else None


def _cell(runs: list[dict[str, Any]]) -> str:
    """converged seeds, median RMSE after the first within (cm), median jumps."""
    converged, rmse = _summary(runs)
    within = np.median([r["within_after_first"] or 0.0 for r in runs])
    cm = "-" if rmse is None else f"{100 * rmse:.1f}"
    jumps = np.median([r["jumps"] for r in runs])
    return f"{converged}/{len(runs)} | {within:.0%} | {cm} | {jumps:.0f}"


READING = [
    "Reading (10 seeds each, measured 2026-12-25; tune's blend chosen by tracking along the "
    "first half, sensormodels.nav2.sharpness: the alphas' share s at the learned laser, then "
    "the laser's share t at that s, each the smallest whose median share of confident scans "
    "followed within 0.2 m is at least 0.95 of the best):",
    "",
    "- The issue's target, for the file tune writes by default (nav2's likelihood_field): met on "
    "both logs (the lines above the reading). FR079: global starts 10/10 as nav2's defaults, "
    "tracking 24.2 cm against 106.6 cm; Intel: 0/10 as the defaults (nothing with nav2's "
    "likelihood_field finds the robot there from 2,000 particles), tracking 22.5 cm against "
    "8.7 m. The check of 2026-12-17 (global starts along the first half, laser and alphas by "
    "one share) wrote FR079's file at blend 0.5 (9/10) and Intel's at 0.75 (tracking 91 cm).",
    "- What the check chose and why: on FR079 the alphas at s = 0.75 (0.062, 0.056, 0.052, "
    "0.059: the learned 0.016, 0.008, 0.002, 0.012 a quarter of the way to nav2's 0.2) follow "
    "the first half within on 75 % of the scans where the learned alphas do on 55 % and s = "
    "0.5 on 70 %; at s = 0.75 every laser share scores 0.74-0.76, so the file keeps nav2's own "
    "laser (t = 0): the learned laser makes no difference to tracking there and costs global "
    "starts (docs/nav2_blends.md: 8-9/10 with a quarter to three quarters of it). On Intel "
    "tracking wants the learned numbers: s = 0.9 scores 0.54, s = 0.75 0.23, and t = 0.75 0.52 "
    "against nav2's laser 0.33. The translated field file itself (sigma_hit at its 5 mm bound) "
    "tracks about as well (Intel 25.2 cm, FR079 26.9 cm) and finds the robot from 0/10 and "
    "4/10 global starts.",
    "- Which nav2 model: likelihood_field_prob (the product over the beams, [PR] Table 6.3) "
    "tracks closest (Intel 8.8-11.4 cm, FR079 6.9 cm) but finds the robot from few global "
    "starts whatever its blend (FR079 2/10 at its chosen blend, 0-3/10 at the others measured "
    "while choosing the check; Intel 3/10): a product of 60 beams is too sharp for 2,000 "
    "particles and nav2 has no annealing. That is why tune's default is nav2's own "
    "likelihood_field; --nav2-model likelihood_field_prob is for robots started from a known "
    "pose. The beam file tracks better than the field on both logs (FR079 14.4 cm at s = 0.25, "
    "9/10 global; Intel 17.1 cm, 10/10 global against the defaults' 0/10).",
    "- Tracking: every learned file tracks far better than nav2's defaults, whose alphas (0.2) "
    "are meant for a robot that reports no odometry worth trusting; much of it is the alphas: "
    "nav2's laser with the learned alphas alone reaches 41.5 cm (Intel) and 24.5 cm (FR079).",
    "- The objective (table below): the translated files give the reference pose more of nav2's "
    "weight than nav2's defaults and than the copy on every model and log, and track better "
    "than the copy (Intel prob 8.4 against 11.0 cm). Wins over single pairs (and the share of "
    "scans where the reference is first) favour the defaults for the cube-sum models: files "
    "made to win pairs (tried while choosing the objective) flatten the factor until the "
    "filter stops following the scans (Intel: within 1 %).",
]


def ranking_lines(ranked: list[dict[str, Any]]) -> list[str]:
    lines = [
        "",
        "## The objective: the reference pose's share of nav2's weight",
        "",
        "Held-out scans (the second half's even scans), the reference pose against 20 poses "
        "perturbed by 5 cm / 0.03 rad: the mean log share of nav2's weight the reference gets "
        "(the translation's objective), the share of scans where it scores highest, the share "
        "of pairs it wins, and the rank correlation between nav2's factor and the learned "
        "model's likelihood over the 21 poses.",
        "",
        "| log | nav2 model | file | mean log share | first | pairs won | rank correlation |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in ranked:
        lines.append(
            f"| {r['log']} | {r['model']} | {r['file']} | {r['mean_log_share']:.3f} | "
            f"{r['first_share']:.1%} | {r['pairwise_share']:.1%} | {r['rank_correlation']:.3f} |"
        )
    return lines


def _tracking_rmse(rows: list[dict[str, Any]], log: str, label: str) -> float:
    """The median tracking RMSE of one file (m; infinite where no seed came within)."""
    rmse = _summary(_runs(rows, log, label, "tracking"))[1]
    return np.inf if rmse is None else rmse


def target_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The issue's target for the file ``tune`` writes by default (nav2's likelihood_field):
    converged from at least as many global starts as nav2's defaults, a tracking RMSE at
    least 30 % lower."""
    lines = [
        "",
        "The file `tune` writes by default (nav2's `likelihood_field`) against nav2's:",
        "",
    ]
    for log in dict.fromkeys(r["log"] for r in rows):
        label = next(
            f
            for f in dict.fromkeys(r["file"] for r in rows if r["log"] == log)
            if f.startswith("tune: likelihood_field (")
        )
        (ours, rmse), (theirs, base) = (
            (_summary(_runs(rows, log, f, "global"))[0], _tracking_rmse(rows, log, f))
            for f in (label, "nav2 defaults")
        )
        seeds = len(_runs(rows, log, label, "global"))
        met = ours >= theirs and rmse <= 0.7 * base
        lines.append(
            f"- {log}, {label}: global starts {ours}/{seeds} against {theirs}/{seeds}; tracking "
            f"RMSE {100 * rmse:.1f} cm against {100 * base:.1f} cm ({rmse / base - 1:+.0%}): "
            + ("met" if met else "not met")
        )
    return lines


def report(rows: list[dict[str, Any]], ranked: list[dict[str, Any]]) -> None:
    seeds = max(r["seed"] for r in rows) + 1
    lines = [
        "# nav2 files under nav2's own scoring",
        "",
        f"`python docs/nav2.py --seeds {seeds}` (machine: {machine()['cpu']}, "
        f"{machine()['cores']} cores). Protocol in the script's notes: learned on the first half "
        "of each log, the filter in nav2 mode (nav2's scoring, odometry model, update "
        "thresholds, KLD resampling at every update, no recovery) on the second half. tune's "
        "files carry the blend of the learned file (translated laser, learned alphas) with "
        "nav2's defaults that its check chose (sensormodels.nav2.sharpness: laser share, "
        "alphas share), beside the learned file itself (translated).",
        "",
        "Per cell: seeds converged (within 0.2 m / 0.1 rad and staying within to the end) | "
        "median share of updates within from the first within on | median RMSE from the first "
        "within on (cm) | median jumps (updates where the estimate moved over 1 m more than the "
        "reference: losing or regaining the robot). nav2 has no relocalization with its "
        "default alpha_slow = alpha_fast = 0, so jumps are what there is of it.",
        "",
        "| log | file | tracking: converged | within | RMSE cm | jumps "
        "| global: converged | within | RMSE cm | jumps |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for log in dict.fromkeys(r["log"] for r in rows):
        for label in dict.fromkeys(r["file"] for r in rows if r["log"] == log):
            cells = [_cell(_runs(rows, log, label, s)) for s in ("tracking", "global")]
            lines.append(f"| {log} | {label} | {cells[0]} | {cells[1]} |")
    lines += target_lines(rows)
    lines += [
        "",
        *READING,
        "",
        "The files (nav2's names; alphas learned on the first half's nav2 steps):",
        "",
    ]
    for log in dict.fromkeys(r["log"] for r in rows):
        for label in dict.fromkeys(r["file"] for r in rows if r["log"] == log):
            doc = next(r["doc"] for r in rows if (r["log"], r["file"]) == (log, label))
            shown = ", ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in doc.items()
            )
            lines.append(f"- {log}, {label}: {shown or 'nav2_amcl defaults'}")
    lines += ranking_lines(ranked)
    (ROOT / "docs" / "nav2.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--log", choices=list(LOGS), help="run this log alone (the others' kept)")
    args = ap.parse_args()
    logs = [name for name, path in LOGS.items() if path.is_file() and args.log in (None, name)]
    if not args.report_only:
        # Runs and rankings of each log, merged with the file's others when written: two
        # processes, one log each, fill one file.
        new = {"runs": [r for name in logs for r in runs(name, args.seeds)]}
        new["rankings"] = [r for name in logs for r in rankings(name)]
        saved = json.loads(OUT.read_text()) if OUT.exists() else {}
        merged = {
            k: [r for r in saved.get(k, []) if r["log"] not in logs] + new[k]
            for k in ("runs", "rankings")
        }
        OUT.write_text(json.dumps(merged, indent=1))
    saved = json.loads(OUT.read_text())
    order = {name: i for i, name in enumerate(LOGS)}
    rows = sorted(saved["runs"], key=lambda r: order[r["log"]])
    ranked = sorted(saved["rankings"], key=lambda r: order[r["log"]])
    report(rows, ranked)


if __name__ == "__main__":
    main()
