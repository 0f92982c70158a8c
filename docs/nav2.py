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
    removed; a global start), for each nav2 model, the laser as sharp as global starts along
    the first half allow (:mod:`sensormodels.nav2.sharpness`), and the translated laser as it
    is."""
    out = {}
    for kind, nav2_kinds in (
        ("likelihood_field", ("likelihood_field_prob", "likelihood_field")),
        ("beam", ("beam",)),
    ):
        tuning = tune(replace(learn, poses=None, pose_kind=None), grid, kind)
        alphas = tuning.motion.document()
        for nav2_kind in nav2_kinds:
            laser = tune_laser(tuning, grid, nav2_kind)
            sharp = choose_sharpness(laser, alphas, tuning.tracked, grid, tuning.confident)
            print("sharpness", nav2_kind, sharp.document(), flush=True)
            out[f"tune: {nav2_kind} (blend {sharp.blend:g})"] = (
                sharp.laser.document() | sharp.alphas
            )
            if sharp.blend < 1:
                out[f"tune: {nav2_kind}, translated (blend 1)"] = laser.document() | alphas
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


def _cell(rows: list[dict[str, Any]]) -> str:
    """converged seeds, median RMSE after the first within (cm), median jumps."""
    converged = sum(r["converged"] for r in rows)
    rmse = [r["rmse_after_first_m"] for r in rows if r["rmse_after_first_m"] is not None]
    within = np.median([r["within_after_first"] or 0.0 for r in rows])
    cm = f"{100 * np.median(rmse):.1f}" if rmse else "-"
    jumps = np.median([r["jumps"] for r in rows])
    return f"{converged}/{len(rows)} | {within:.0%} | {cm} | {jumps:.0f}"


READING = [
    "Reading (10 seeds each, measured 2026-12-17, tune with its two passes, later rounds kept "
    "only while they track at least 0.75 of the best round's share, and the sharpness check "
    "blending laser and alphas):",
    "",
    "- Tracking: every learned file tracks far better than nav2's defaults, whose alphas (0.2) "
    "are meant for a robot that reports no odometry worth trusting: on Intel the defaults are "
    "within 0.2 m on 1 % of the updates (RMSE 8.7 m), the tune prob and beam files at their "
    "blends on 96 % / 71 % at 10.1 / 21.9 cm, 10/10 converged; on FR079 the defaults end "
    "within but are off 67 % of the way (RMSE 1.07 m) where the tune prob file (blend 0.75) "
    "stays within on 99 % at 6.9 cm and the likelihood_field file (blend 0.5) on 70 % at "
    "24.6 cm, 10/10 converged. Much of it is the alphas: nav2's laser defaults with the learned "
    "alphas alone reach 24 % / 42 cm (Intel) and 74 % / 25 cm (FR079); docs/nav2_blends.md "
    "separates the two on FR079.",
    "- FR079's tune alphas now come from round 1 alone (0.016, 0.008, 0.0024, 0.012; fit at "
    "the corrected poses: 0.020, 0.0086, 0.0086, 0.017): round 2, tracked with them, was "
    "confident on 47 % of the steps against round 1's 84 % and learned an alpha1 of 0.11 "
    "(the file of 2026-12-16 carried it).",
    "- Which nav2 model: likelihood_field_prob (the product over the beams, [PR] Table 6.3) "
    "tracks best on both logs once blended (Intel 10.1 cm, FR079 6.9 cm); unblended it is "
    "fragile on FR079 (tune 0/10, fit 2/10: a file that loses the robot once does not find it "
    "again without tempering). The likelihood_field file at Intel's blend 0.75 follows badly "
    "(36 %, 91 cm): the blend the check chose there is too flat for tracking on that log.",
    "- Global starts with nav2's 2,000 particles: on Intel nothing converges from the defaults "
    "(0/10); the tune beam file (blend 0.75) converges on 10/10 and the prob file on 5/10, "
    "where the unblended files did on 1-2/10. On FR079 the defaults converge on 10/10 by the "
    "criterion (the last update within; within only 35 % of the time), the tune "
    "likelihood_field file (blend 0.5) on 9/10 (within 69 % of the time), the beam file on "
    "4/10 (up from 1/10), the prob file on 1/10: one start short for nav2's default model, "
    "far short for the others. The check's global starts on FR079's first half have little "
    "power (nav2's defaults find the robot there from 0-1 of 3), and it blends laser and "
    "alphas by one share, where on FR079 the cells that converge as often as the defaults "
    "and track 30 % better are off that diagonal (docs/nav2_blends.md: nav2's laser or a "
    "quarter of the learned one, with alphas at 0.25-0.75 of the learned).",
    "- The objective (table below): the translated files give the reference pose more of nav2's "
    "weight than nav2's defaults and than the copy on every model and log, and track better "
    "than the copy (Intel prob 8.4 against 11.0 cm). Across models the share does not foresee "
    "FR079's prob failure (its share is the best there), which is a matter of the whole run, "
    "not of single scans. Wins over single pairs (and the share of scans where the reference "
    "is first) favour the defaults for the cube-sum models: files made to win pairs (tried "
    "while choosing the objective) flatten the factor until the filter stops following the "
    "scans (Intel: within 1 %).",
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
        "nav2's defaults that its sharpness check chose (sensormodels.nav2.sharpness), beside "
        "the learned file itself (translated, blend 1).",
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
            cells = [
                _cell([r for r in rows if (r["log"], r["file"], r["start"]) == (log, label, s)])
                for s in ("tracking", "global")
            ]
            lines.append(f"| {log} | {label} | {cells[0]} | {cells[1]} |")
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
    args = ap.parse_args()
    saved = json.loads(OUT.read_text()) if OUT.exists() else {}
    rows, ranked = saved.get("runs", []), saved.get("rankings", [])
    logs = [name for name, path in LOGS.items() if path.is_file()]
    if not args.report_only:
        rows = []
        for name in logs:
            rows += runs(name, args.seeds)
            OUT.write_text(json.dumps({"runs": rows, "rankings": ranked}, indent=1))
    if not ranked or not args.report_only:
        ranked = [r for name in logs for r in rankings(name)]
        OUT.write_text(json.dumps({"runs": rows, "rankings": ranked}, indent=1))
    report(rows, ranked)


if __name__ == "__main__":
    main()
