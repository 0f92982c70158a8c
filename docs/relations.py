"""Scan matching, laser odometry and localization scored by the SLAM benchmark's ground truth
(Kümmerle et al. 2009's relations). Writes ``docs/relations.md``, ``docs/relations.json`` and
``docs/img/relations-error.png``.

Run from the repository root: ``python docs/relations.py [--report-only]`` (needs
``../shared/data``: the raw benchmark logs, their relations, FR079's corrected log and the
benchmark maps; Intel's corrected log is in ``data/``). Every figure is a ``sensormodels
benchmark relations`` command, run here through the CLI so that the page's commands are the
ones measured:

- the relations' own error, from the triangles they close
  (:func:`sensormodels.evaluation.relations.own_error`);
- ``--method reference``: the corrected log's poses (GMapping's), keyed to the raw scans;
- ``--method pairwise``: the scan-to-scan matcher and point-to-line ICP on every local relation
  (its odometry guess within 0.3 m / 10 degrees), from that guess, and the fitted-line ICP
  from the matcher's pose; how far the matcher's and ICP's estimates are apart, pair by pair;
- ``--method laser-odometry``: each raw scan matched to a local map of its last 30 keyframes
  (a scan is one 0.5 m or 20 degrees from the last), chained;
- ``--method localize``: the particle filter tracking every raw scan on the map built from the
  corrected log, and on the benchmark's map_server map, from the corrected log's first pose
  (FR079 with ``alpha3: 4.0``, docs/localization.md).

The relations are motions of the robot pose the raw logs' FLASER records write; in FR079's the
laser is 4 cm behind it (``sensormodels.io.carmen`` reads that pose and the mount), while the
corrected FR079 log writes the laser's pose: its poses are carried to the raw log's robot
(``sensormodels.scan.raw_robot_poses``). Scored as the laser's motions instead (before
2026-12-25), FR079's figures were 0.3-1.2 cm worse: the matcher's median 2.37 cm against 2.10,
the corrected poses' 4.70 against 3.87.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import sensormodels as sm
from sensormodels.cli import main as cli
from sensormodels.evaluation.relations import (
    key_to_scans,
    own_error,
    read_relations,
    relation_errors,
)

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG, LOGS, ROOT, SHARED, machine

OUT = ROOT / "docs" / "relations"
#: Kümmerle et al. 2009's mean translation errors (m) as the relations issue quotes them.
PUBLISHED = {
    "Intel": {"sequential scan matching": 0.220, "graph mapping": 0.031},
    "FR079": {"sequential scan matching": 0.258, "graph mapping": 0.056},
}
RAW = {"Intel": "intel", "FR079": "fr079"}
MAPS = {"Intel": "intel-benchmark.yaml", "FR079": "fr079-benchmark.yaml"}
#: FR079's odometry never reports reversing: the filter needs alpha3 4 (docs/localization.md).
PARAMS = {"FR079": "laser_model_type: likelihood_field\nalpha3: 4.0\n"}


def run(*argv: str) -> dict[str, Any]:
    """A ``sensormodels`` command's JSON report and its CPU seconds."""
    out, start = io.StringIO(), time.process_time()
    with contextlib.redirect_stdout(out):
        code = cli([*argv, "--json"])
    if code != 0:
        raise SystemExit(f"sensormodels {' '.join(argv)}: exit {code}")
    report: dict[str, Any] = json.loads(out.getvalue())
    print(" ".join(argv), f"{time.process_time() - start:.0f} s", flush=True)
    return report | {"command": "sensormodels " + " ".join(argv)}


def one_log(name: str, work: Path) -> dict[str, Any]:
    """Every method's report on log ``name``, with the trajectories' per-relation errors."""
    raw = str(SHARED / "slam-benchmark" / f"{RAW[name]}.clf.gz")
    relations = str(SHARED / "slam-benchmark" / f"{RAW[name]}.relations")
    corrected = str(LOGS[name])
    built = str(work / f"{name}-map.yaml")
    cli(["map", "build", corrected, "--out", built])
    common = ["--relations", relations]
    params = []
    if name in PARAMS:
        (work / f"{name}.yaml").write_text(PARAMS[name])
        params = ["--params", str(work / f"{name}.yaml")]
    out: dict[str, Any] = {"own": own_error(read_relations(relations))}
    out["reference"] = run("benchmark", "relations", corrected, "--raw", raw, *common)
    out["pairwise"] = run("benchmark", "relations", raw, *common, "--method", "pairwise")
    trajectories = {}
    benchmark_map = str(SHARED / "maps" / MAPS[name])
    for key, extra in (
        ("laser odometry", ["--method", "laser-odometry"]),
        ("localize, map of the corrected log", ["--method", "localize", "--map", built]),
        ("localize, benchmark map", ["--method", "localize", "--map", benchmark_map]),
    ):
        path = work / f"{name}-{len(trajectories)}.txt"
        if key.startswith("localize"):
            extra += ["--start-from", corrected, *params]
        out[key] = run("benchmark", "relations", raw, *common, *extra, "--out", str(path))
        trajectories[key] = np.loadtxt(path)
    out["along"] = along(raw, relations, trajectories)
    return out


def along(raw: str, relations: str, trajectories: dict[str, np.ndarray]) -> dict[str, Any]:
    """Each trajectory's translation error per relation, by the relation's first stamp (s from
    the log's start), for the picture."""
    log, rel = sm.read_log(raw), read_relations(relations)
    i, j = key_to_scans(rel, log.stamps)
    ok = (i >= 0) & (j >= 0)
    out: dict[str, Any] = {"t": np.round(log.stamps[i[ok]] - log.stamps[0], 2).tolist()}
    for key, rows in trajectories.items():
        errors, _ = relation_errors(rows[:, 1:4], i[ok], j[ok], rel.motion[ok])
        out[key] = np.round(errors, 5).tolist()
    return out


def picture(results: dict[str, dict[str, Any]]) -> None:
    fig, axes = plt.subplots(len(results), 1, figsize=(9, 3.2 * len(results)), squeeze=False)
    for ax, (name, r) in zip(axes[:, 0], results.items(), strict=True):
        t = np.array(r["along"]["t"])
        for key, style in (
            ("laser odometry", dict(color="tab:orange", s=4)),
            ("localize, map of the corrected log", dict(color="tab:blue", s=4)),
        ):
            ax.scatter(t, r["along"][key], label=key, alpha=0.6, **style)
        ax.axhline(r["own"]["translation_median_m"], color="k", lw=0.8, ls="--",
                   label="the relations' own median error")  # fmt: skip
        ax.set_yscale("log")
        ax.set_ylabel("relation error (m)")
        ax.set_title(f"{name}: translation error of each relation along the log")
        ax.legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("first scan of the relation (s from the log's start)")
    fig.tight_layout()
    fig.savefig(IMG / "relations-error.png", dpi=110)


def rows(name: str, r: dict[str, Any]) -> list[str]:
    own = r["own"]
    lines = [
        f"| {name} | the relations' own error ({own['triangles']} triangles) | | | "
        f"{100 * own['translation_median_m']:.2f} | | {own['rotation_median_rad']:.4f} | |"
    ]
    for key, label in (
        ("reference", "corrected poses (GMapping's)"),
        ("laser odometry", "laser odometry, local map of 30 keyframes"),
        ("localize, map of the corrected log", "localization, map of the corrected log"),
        ("localize, benchmark map", "localization, benchmark map"),
    ):
        t, rot = r[key]["translation_error_m"], r[key]["rotation_error_rad"]
        lines.append(
            f"| {name} | {label} | {r[key]['relations']} | {t['mean']:.4f} | "
            f"{100 * t['median']:.2f} | {t['p95']:.3f} | {rot['median']:.4f} | "
            f"{_ms(r[key])} |"
        )
    return lines


def _ms(report: dict[str, Any]) -> str:
    return f"{report['ms_per_scan']:.1f}" if "ms_per_scan" in report else "-"


def pair_rows(name: str, r: dict[str, Any]) -> list[str]:
    p = r["pairwise"]
    ours, icp = p["translation_error_m"], p["icp"]["translation_error_m"]
    turns = p["rotation_error_rad"]["median"], p["icp"]["rotation_error_rad"]["median"]
    floor = r["own"]["translation_median_m"]
    fitted = p["fitted_line_icp"]["translation_error_m"]["median"]
    polyline = p["polyline_icp"]["translation_error_m"]["median"]
    apart = p["matcher_vs_icp"]["translation_m"]["median"]
    return [
        f"| {name} | {p['relations']} | {100 * ours['median']:.2f} | "
        f"{100 * icp['median']:.2f} | {ours['median'] / icp['median']:.2f} | "
        f"{100 * fitted:.2f} | {100 * polyline:.2f} | {polyline / icp['median']:.2f} | "
        f"{100 * apart:.2f} | {turns[0]:.4f} | {turns[1]:.4f} | "
        f"{100 * floor:.2f} | {100 * 0.85 * icp['median']:.2f} |"
    ]


def reading(results: dict[str, dict[str, Any]]) -> list[str]:
    """What the tables say, with their numbers."""
    out = []
    for name, r in results.items():
        own, pair = r["own"], r["pairwise"]
        odo = r["laser odometry"]["translation_error_m"]
        loc = r["localize, map of the corrected log"]["translation_error_m"]["mean"]
        reference = r["reference"]["translation_error_m"]["mean"]
        half = PUBLISHED[name]["sequential scan matching"] / 2
        graph = PUBLISHED[name]["graph mapping"]
        ours, icp = (
            pair["translation_error_m"]["median"],
            pair["icp"]["translation_error_m"]["median"],
        )
        floor = own["translation_median_m"]
        apart = pair["matcher_vs_icp"]["translation_m"]["median"]
        polyline = pair["polyline_icp"]["translation_error_m"]["median"]
        out.append(
            f"- {name}: localization on the map, every relation, mean {loc:.4f} m against graph "
            f"mapping's {graph:.3f} ({met(loc <= graph)}) and the corrected poses' own "
            f"{reference:.4f} m (over its {r['reference']['relations']} relations). Laser "
            f"odometry mean {odo['mean']:.3f} m against the target {half:.3f} "
            f"({met(odo['mean'] <= half)}): its median is {100 * odo['median']:.1f} cm; the "
            "mean is the drift of a chained matcher across the loops (the picture's orange "
            "arcs), and one chain's: docs/laser_odometry.md has its spread over where the "
            "chain starts. Pairwise, the matcher's median "
            f"{100 * ours:.2f} cm against ICP's {100 * icp:.2f} cm ({met(ours <= 0.85 * icp)}), "
            f"refined on the polylines {100 * polyline:.2f} cm ({polyline / icp:.2f}x ICP's); "
            f"the relations' own median error {100 * floor:.2f} cm ({own['triangles']} "
            f"triangles), so the target {100 * 0.85 * icp:.2f} cm is "
            + ("below what these relations can measure" if 0.85 * icp < floor else "above it")
            + f"; the matcher and ICP are {100 * apart:.2f} cm apart (median a pair), "
            + (
                "a fraction of the error each has against the relations: an error they share."
                if apart < 0.5 * ours
                else "as far as each is from the relations."
            )
        )
    return out


def met(ok: bool) -> str:
    return "met" if ok else "not met"


def report(results: dict[str, dict[str, Any]]) -> None:
    lines = [
        "# Scored by the SLAM benchmark's relations",
        "",
        f"`python docs/relations.py` ({time.strftime('%Y-%m-%d')}; machine: {machine()}). The "
        "commands are in docs/relations.json; the method of each in the script's notes.",
        "",
        "## Trajectories over the whole raw logs, every relation",
        "",
        "Translation error: mean (m), median (cm), p95 (m); rotation median (rad); CPU ms a scan "
        "(it moves with the shared machine's other work: 1.7-2.8 ms on a quieter run of the same "
        "code, when point-to-line ICP's pair took 2.8 ms against 4.6 an hour later).",
        "",
        "| log | trajectory | relations | mean m | median cm | p95 m | rotation median rad | "
        "ms a scan |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines += rows(name, r)
    lines += [
        "",
        "Kümmerle et al. 2009's mean translation errors (m), as the issue quotes them: "
        + "; ".join(
            f"{name} " + ", ".join(f"{k} {v:.3f}" for k, v in pub.items())
            for name, pub in PUBLISHED.items()
        )
        + ". The targets: laser odometry at half of sequential scan matching (0.110, 0.129), "
        "localization at graph mapping's.",
        "",
        "## Pairwise, the local relations",
        "",
        "From the odometry guess, every relation whose guess is within 0.3 m / 10 degrees. The "
        "relations' own median error (from their triangles) is the floor no matcher's error "
        "can be measured below; the target is 0.85x ICP's median. A third estimator beside "
        "them: symmetric ICP on lines fitted to each scan's neighbourhoods "
        "(`sensormodels.icp.point_to_fitted_line`, 10 cm), refining the matcher's pose: where "
        "three estimators this different agree (FR079's 360-beam scans), what is left is in "
        "the pairs, not in any one of them; on Intel's 1-degree scans a 10 cm neighbourhood "
        "holds few points at range and the fitted lines do worse. A fourth: symmetric ICP "
        "on each scan's polyline (`sensormodels.icp.point_to_polyline`) from the matcher's "
        "pose, the refinement that comes nearest the noise bound on simulated scans of 1 cm "
        "noise (docs/matcher_bound.md).",
        "",
        "The matcher and ICP apart: the median distance between their two estimates of each "
        "pair. Where it is a fraction of their error against the relations, that error is one "
        "they share: an estimator that met 0.85x ICP's median would have to land, pair by "
        "pair, farther from ICP than the two are from each other, towards the relations.",
        "",
        "| log | relations | matcher median cm | ICP median cm | ratio | fitted-line ICP "
        "median cm | polyline ICP median cm | ratio to ICP | matcher and ICP apart, median cm "
        "| matcher rotation rad | ICP rotation rad | the relations' own cm | target cm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines += pair_rows(name, r)
    lines += ["", "![relation error along each log](img/relations-error.png)", ""]
    lines += ["## Reading", "", *reading(results), ""]
    OUT.with_suffix(".md").write_text("\n".join(lines))
    OUT.with_suffix(".json").write_text(json.dumps(results) + "\n")
    print("\n".join(lines))


def main() -> None:
    if "--report-only" in sys.argv:
        results = json.loads(OUT.with_suffix(".json").read_text())
        picture(results)
        report(results)
        return
    if not (SHARED / "slam-benchmark").exists():
        raise SystemExit(f"{SHARED / 'slam-benchmark'}: absent; this page needs ../shared/data")
    with tempfile.TemporaryDirectory() as tmp:
        results = {name: one_log(name, Path(tmp)) for name in RAW}
    picture(results)
    report(results)


if __name__ == "__main__":
    main()
