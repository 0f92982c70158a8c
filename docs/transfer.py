"""How the beam model carries to logs it was not learned on: writes ``docs/transfer.md``.

Run from the repository root: ``python docs/transfer.py`` (needs ``../shared/data``). The four
corrected logs of ``../shared/data/carmen`` (Intel, FR079, ACES, CSAIL), each under the
held-out protocol of :func:`sensormodels.evaluation.held_out.held_out_split` (its map from the
even scans, fits on scans 1 mod 4, scores on scans 3 mod 4). Scored on each log's held-out
scans: the model learned on each log (itself included), the model pooled on the three others
(one EM over their fit scans, each log at its own laser's max range:
:func:`~sensormodels.models.beam.fit_beam_em` with sequences; every reading weighted alike, and
every log alike), and the nav2 and ROS 1 AMCL defaults (normalised). A model is scored at the
scored log's max range.

The second table: the richer models learned on each log's fit scans, scored on its held-out
scans: [PR]'s one sigma_hit, the range law (sigma = sigma_hit + sigma_hit_slope z*), a model a
bin of incidence angle (:class:`~sensormodels.models.beam_incidence.IncidenceParams`), the one
:func:`~sensormodels.learning.select_beam_model` chooses on the fit scans alone, and the range
law pooled on the other three logs.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import sensormodels as sm
from sensormodels import learning
from sensormodels.evaluation.held_out import held_out_split, mean_log_likelihood
from sensormodels.io.amcl import read_amcl
from sensormodels.mapping import build_map
from sensormodels.models.beam import fit_beam_em
from sensormodels.models.likelihood_field import distance_log_likelihood

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT, SHARED, machine

CARMEN = SHARED / "carmen"
NAMES = {
    "Intel": "intel-corrected",
    "FR079": "freiburg-079-corrected",
    "ACES": "aces-corrected",
    "CSAIL": "csail-corrected",
}


def split(path: Path) -> dict:
    """A log's fit and score readings under the held-out protocol."""
    log = sm.read_log(path)
    map_scans, fit_scans, score_scans = held_out_split(len(log))
    grid = build_map(log.select(map_scans), 0.05).grid
    return {
        "log": log,
        "grid": grid,
        "fit_scans": fit_scans,
        "range": log.range_max,
        "fit": learning.beam_data(log, grid, fit_scans),
        "score": learning.beam_data(log, grid, score_scans),
    }


def field_laws(logs: dict) -> list:
    """Per log: the likelihood field's held-out score (its distances' mixture) with one sigma
    and with the range law, each learned on the fit scans, and the law chosen there."""
    rows = []
    for target, d in logs.items():
        log, grid, scans = d["log"], d["grid"], held_out_split(len(d["log"]))[2]
        dist, z = (
            learning.end_point_distances(log, grid, scans),
            learning.end_point_ranges(log, scans),
        )
        scores = {}
        for law in ("constant", "linear"):
            params = learning.fit_field(log, grid, d["fit_scans"], law).params
            scores[law] = distance_log_likelihood(params, dist, z)
            scores[f"{law} params"] = params
        scores["chosen"] = learning.select_field_law(log, grid, d["fit_scans"])[0]
        rows.append((target, scores))
    return rows


def field_table(rows: list) -> list[str]:
    lines = [
        "| scored on | one sigma_hit | range law | gain | chosen on the fit scans | law |",
        "|---|---|---|---|---|---|",
    ]
    for target, s in rows:
        p = s["linear params"]
        lines.append(
            f"| {target} | {s['constant']:.4f} | {s['linear']:.4f} | "
            f"{s['linear'] - s['constant']:+.4f} | {s['chosen']} | "
            f"{100 * p.sigma_hit:.2f} cm + {1000 * p.sigma_hit_slope:.1f} mm/m |"
        )
    return lines


def richer(logs: dict) -> list:
    """Per log: the held-out score of each richer model, the selection, the pooled law."""
    rows = []
    for target, d in logs.items():
        scores = {}
        for name in learning.CANDIDATES:
            model = learning.fit_candidate(name, d["fit"], d["grid"], d["log"])
            scores[name] = learning.score_candidate(model, d["score"], d["grid"], d["log"])
        chosen = learning.select_beam_model(d["log"], d["grid"], d["fit_scans"])
        scores["selected"] = learning.score_candidate(chosen.model, d["score"], d["grid"], d["log"])
        others = [n for n in logs if n != target]
        pool = [[logs[n]["fit"].z for n in others], [logs[n]["fit"].z_exp for n in others]]
        law = fit_beam_em(*pool, [logs[n]["range"] for n in others], sigma_law="linear").params
        scores["pooled law"] = mean_log_likelihood(at_range(law, d["range"]), d["score"])
        nav2 = read_amcl("nav2-defaults", d["range"], "beam").laser
        scores["nav2-defaults"] = mean_log_likelihood(nav2, d["score"])
        rows.append((target, chosen, scores))
    return rows


def at_range(params: sm.BeamParams, max_range: float) -> sm.BeamParams:
    return dataclasses.replace(params, max_range=max_range)


def main() -> None:
    start = time.perf_counter()
    logs = {name: split(CARMEN / f"{stem}.log.gz") for name, stem in NAMES.items()}
    own = {n: fit_beam_em(d["fit"].z, d["fit"].z_exp, d["range"]).params for n, d in logs.items()}
    rows = []
    for target, d in logs.items():
        others = [n for n in logs if n != target]
        pool = (
            [logs[n]["fit"].z for n in others],
            [logs[n]["fit"].z_exp for n in others],
            [logs[n]["range"] for n in others],
        )
        pooled = fit_beam_em(*pool).params
        alike = fit_beam_em(*pool, log_weights="alike").params
        scores = {
            n: mean_log_likelihood(at_range(p, d["range"]), d["score"]) for n, p in own.items()
        }
        scores["pooled"] = mean_log_likelihood(at_range(pooled, d["range"]), d["score"])
        scores["alike"] = mean_log_likelihood(at_range(alike, d["range"]), d["score"])
        for key in ("nav2-defaults", "ros1-defaults"):
            scores[key] = mean_log_likelihood(read_amcl(key, d["range"], "beam").laser, d["score"])
        rows.append((target, len(d["score"]), (pooled, alike), scores))
    write(rows, (richer(logs), field_laws(logs)), list(logs), time.perf_counter() - start)


#: The columns after the per-log models: the two pools and the AMCL defaults.
POOLS = {"pooled": "every reading alike", "alike": "every log alike"}
DEFAULTS = ("nav2-defaults", "ros1-defaults")


def table(rows: list, names: list[str]) -> list[str]:
    """A row a scored log: each model's score, the best learned elsewhere in bold."""
    head = [f"learned on {n}" for n in names] + [
        "pooled on the other three, every reading alike",
        "the same, every log alike",
        "nav2 defaults",
        "ROS 1 defaults",
        "pooled - nav2 (readings alike, logs alike)",
    ]
    lines = ["| scored on | beams | " + " | ".join(head) + " |", "|---|---|" + "---|" * len(head)]
    for target, beams, _, s in rows:
        elsewhere = max(v for k, v in s.items() if k != target and k not in DEFAULTS)
        cells = []
        for k in [*names, *POOLS, *DEFAULTS]:
            text = f"{s[k]:.3f}" + (" (own)" if k == target else "")
            cells.append(f"**{text}**" if s[k] == elsewhere and k != target else text)
        gains = ", ".join(f"{s[k] - s['nav2-defaults']:+.3f}" for k in POOLS)
        lines.append(f"| {target} | {beams:,} | " + " | ".join(cells) + f" | {gains} |")
    return lines


def reading(rows: list, names: list[str]) -> list[str]:
    """What the table says of the pools, counted."""

    def count(key: str, other: str) -> int:
        return sum(1 for _, _, _, s in rows if s[key] > s[other])

    def best_other(key: str) -> int:
        return sum(1 for t, _, _, s in rows if s[key] >= max(s[n] for n in names if n != t))

    out = []
    for key, what in POOLS.items():
        out.append(
            f"- Pooled on the other three, {what}: beats nav2's defaults on "
            f"{count(key, 'nav2-defaults')} of {len(rows)} logs and ROS 1's on "
            f"{count(key, 'ros1-defaults')}; at least as good as the best single other log's "
            f"model on {best_other(key)}."
        )
    return [
        *out,
        "",
        "Every reading alike, the largest log (FR079, ten times the others' beams) dominates "
        "the pool; every log alike, each of the three counts as much.",
    ]


RICHER = {
    "constant": "one sigma_hit",
    "linear": "range law",
    "incidence": "per incidence bin",
    "selected": "selected on the fit scans",
    "pooled law": "range law pooled on the other three",
    "nav2-defaults": "nav2 defaults",
}


def richer_table(rows: list) -> list[str]:
    """The richer models' table and what it says, counted."""
    head = [*RICHER.values(), "chosen (validation scores)"]
    lines = ["| scored on | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for target, chosen, s in rows:
        picks = ", ".join(f"{k} {v:.3f}" for k, v in chosen.scores.items())
        cells = [f"{s[k]:.3f}" for k in RICHER]
        lines.append(f"| {target} | " + " | ".join(cells) + f" | {chosen.name} ({picks}) |")

    def wins(key: str, other: str) -> int:
        return sum(1 for _, _, s in rows if s[key] > s[other])

    n = len(rows)
    return [
        *lines,
        "",
        f"- The selected model beats one sigma_hit on {wins('selected', 'constant')} of {n} logs "
        f"and nav2's defaults on {wins('selected', 'nav2-defaults')} of {n}; the range law "
        f"beats one sigma_hit on {wins('linear', 'constant')} of {n}, the incidence bins beat "
        f"the range law on {wins('incidence', 'linear')} of {n}.",
        f"- The range law pooled on the other three beats nav2's defaults on "
        f"{wins('pooled law', 'nav2-defaults')} of {n} logs, and the one sigma_hit learned on "
        f"the log itself on {wins('pooled law', 'constant')} of {n}.",
    ]


def write(rows: list, richer_rows: tuple, names: list[str], seconds: float) -> None:
    rich, fields = richer_rows
    m = machine()
    lines = [
        "# The beam model on logs it was not learned on",
        "",
        f"`python docs/transfer.py` ({seconds:.0f} s; machine: {m['cpu']}, {m['cores']} cores). "
        "Protocol in the script's notes: every score on held-out scans of the scored log (its "
        "map from other scans of it), a model scored at the scored log's max range. Nats per "
        "beam, higher is better; **bold**: the best model learned elsewhere.",
        "",
        *table(rows, names),
        "",
        *reading(rows, names),
        "",
        "## Richer models: the noise growing with range and with incidence",
        "",
        "Nats per beam on each log's held-out scans, each model learned on the log's fit "
        "scans (the pooled one on the other logs' fit scans). Chosen: the model "
        "`learning.select_beam_model` picks on the fit scans alone (learned on every other fit "
        "scan, scored on the rest).",
        "",
        *richer_table(rich),
        "",
        "## The likelihood field's range law",
        "",
        "Mean log-likelihood an end point of each log's held-out scans under the distance "
        "mixture the field's EM fits (`models.likelihood_field.distance_log_likelihood`), one "
        "sigma_hit against sigma_hit + sigma_hit_slope z (z the reading), each learned on the "
        "fit scans; chosen: `learning.select_field_law` on the fit scans alone.",
        "",
        *field_table(fields),
        "",
        "The pooled models (each from the three logs other than the one scored):",
        "",
    ]
    for target, _, pair, _ in rows:
        for p, what in zip(pair, POOLS.values(), strict=True):
            lines.append(
                f"- without {target}, {what}: z_hit {p.z_hit:.4f}, z_short {p.z_short:.4f}, "
                f"z_max {p.z_max:.4f}, z_rand {p.z_rand:.4f}, sigma_hit {p.sigma_hit:.4f} m, "
                f"lambda_short {p.lambda_short:.3g}"
            )
    lines += ["", "The models chosen, learned on each log's fit scans:", ""]
    for target, chosen, _ in rich:
        m = chosen.model
        if isinstance(m, sm.BeamParams):
            lines.append(
                f"- {target}, {chosen.name}: sigma_hit {m.sigma_hit:.4f} m, slope "
                f"{m.sigma_hit_slope:.4f} m/m"
            )
            continue
        bins = "; ".join(
            f"{b['incidence_deg'][0]:g}-{b['incidence_deg'][1]:g} deg: "
            f"{100 * b['sigma_hit']:.1f} cm + {1000 * b['sigma_hit_slope']:.1f} mm/m"
            for b in m.describe()
        )
        lines.append(f"- {target}, {chosen.name}: {bins}")
    (ROOT / "docs" / "transfer.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
