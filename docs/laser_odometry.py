"""Laser odometry's local map: how many keyframes, how far apart. Writes
``docs/laser_odometry.md`` and ``docs/laser_odometry.json``.

Run from the repository root: ``python docs/laser_odometry.py`` (needs ``../shared/data``; about
20 minutes on two cores). :func:`sensormodels.matching.local_map_odometry` at each setting of
``SETTINGS`` (the first, the last 10 scans every scan, was the default before 2026-12-25):

- on the raw benchmark logs (Intel, FR079), scored by every relation of Kümmerle et al. 2009,
  as ``sensormodels benchmark relations --method laser-odometry`` scores it: the logs the
  default was chosen on;
- on the corrected ACES and CSAIL logs, which no setting was chosen on, scored by relations
  drawn from their own corrected poses (GMapping's, a few cm off; docs/relations.md measures
  the corrected poses of Intel and FR079 at 3.6 and 5.8 cm mean): every pair of scans at most
  1 m apart (the benchmark's relations join scans that see the same place, 99 % of them within
  1 m), the motion between the two corrected poses.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm
from sensormodels.evaluation.relations import (
    Relations,
    motion_errors,
    read_relations,
    score_relations,
    summary,
)
from sensormodels.matching import KEYFRAMES, local_map_odometry

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT, SHARED, machine

#: (keyframes, distance m, angle deg): the old default, the one before it, and around today's.
SETTINGS = [
    (10, 0.0, 0.0),
    (10, 0.2, 10.0),
    (20, 0.5, 20.0),
    (30, 0.5, 20.0),
    (40, 0.5, 20.0),
    (30, 0.3, 15.0),
    (30, 0.7, 30.0),
]
#: The default setting as SETTINGS writes it.
DEFAULT = (KEYFRAMES[0], KEYFRAMES[1], round(float(np.degrees(KEYFRAMES[2])), 1))
BENCHMARK = {"Intel": "intel", "FR079": "fr079"}
#: Half of Kümmerle et al. 2009's sequential scan matching (m), the relations issue's targets.
TARGETS = {"Intel": 0.110, "FR079": 0.129}
HELD_OUT = {"ACES": "aces-corrected.log.gz", "CSAIL": "csail-corrected.log.gz"}
#: The held-out logs' relations: pairs of scans at most this far apart (m).
NEAR = 1.0
#: First scans of the default's chains over the benchmark logs: a chain's mean moves with
#: where it starts (the relations before it are skipped, none of Intel's or FR079's).
STARTS = [0, 1, 2, 3, 5, 8]


def near_pairs(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair i < j of ``poses`` at most :data:`NEAR` apart."""
    gaps = np.hypot(*(poses[None, :, :2] - poses[:, None, :2]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(gaps <= NEAR, k=1))
    return i, j


@functools.cache
def read(name: str) -> sm.ScanLog:
    """Log ``name``, read once a process (each worker runs it at several settings)."""
    if name in BENCHMARK:
        return sm.read_log(SHARED / "slam-benchmark" / f"{BENCHMARK[name]}.clf.gz")
    return sm.read_log(SHARED / "carmen" / HELD_OUT[name])


def one(job: tuple[str, tuple[int, float, float]], first: int = 0) -> dict[str, Any]:
    """One log at one setting, the chain from scan ``first``: the trajectory's relation error
    and its CPU ms a scan."""
    name, (keep, distance, angle) = job
    log = read(name)
    log = log.select(np.arange(first, len(log)))
    start = time.process_time()
    trajectory = local_map_odometry(
        log, keep, keyframe_distance=distance, keyframe_angle=np.radians(angle)
    )
    ms = 1e3 * (time.process_time() - start) / len(log)
    if name in BENCHMARK:
        relations: Relations = read_relations(
            SHARED / "slam-benchmark" / f"{BENCHMARK[name]}.relations"
        )
        scored = score_relations(log, trajectory, relations)
    else:
        i, j = near_pairs(log.poses)
        t, r = motion_errors(
            sm.relative(trajectory[i], trajectory[j]), sm.relative(log.poses[i], log.poses[j])
        )
        scored = {
            "relations": len(i),
            "translation_error_m": summary(t),
            "rotation_error_rad": summary(r),
        }
    mean = scored["translation_error_m"]["mean"]
    print(name, keep, distance, angle, first, f"{mean:.4f}", flush=True)
    head = {"log": name, "setting": [keep, distance, angle], "first": first, "ms_per_scan": ms}
    return head | scored


def started(job: tuple[str, int]) -> dict[str, Any]:
    """The default setting on benchmark log ``job[0]``, the chain from scan ``job[1]``."""
    return one((job[0], DEFAULT), job[1])


def report(rows: list[dict[str, Any]], starts: list[dict[str, Any]]) -> None:
    names = [*BENCHMARK, *HELD_OUT]
    default = list(DEFAULT)
    lines = [
        "# Laser odometry's local map",
        "",
        f"`python docs/laser_odometry.py` ({time.strftime('%Y-%m-%d')}; machine: {machine()}). "
        "`local_map_odometry` over each whole log at each setting: the keyframes kept, and "
        "how far (m, or degrees) a scan must be from the last keyframe to become one (0 and "
        "0: every scan). Mean translation error (m) over every relation; Intel and FR079 by "
        "the benchmark's relations (targets 0.110 and 0.129, half of Kümmerle et al.'s "
        "sequential scan matching), ACES and CSAIL by relations from their own corrected "
        f"poses (every pair within {NEAR} m; the corrected poses are GMapping's, a few cm "
        "off). The default was chosen on Intel and FR079; ACES and CSAIL were not looked at "
        "when choosing it.",
        "",
        "| keyframes | distance m | angle deg | " + " | ".join(names) + " | ms a scan (Intel) |",
        "|---|---|---|" + "---|" * (len(names) + 1),
    ]
    for setting in SETTINGS:
        cells = {r["log"]: r for r in rows if r["setting"] == list(setting)}
        mark = " (default)" if list(setting) == default else ""
        lines.append(
            f"| {setting[0]}{mark} | {setting[1]} | {setting[2]:g} | "
            + " | ".join(f"{cells[n]['translation_error_m']['mean']:.3f}" for n in names)
            + f" | {cells['Intel']['ms_per_scan']:.1f} |"
        )
    relations = {r["log"]: r["relations"] for r in rows}
    lines += ["", "## Where the chain starts", "",
              "The default, its chain started at each of these scans of the raw log (the "
              "relations' stamps all come later): mean translation error (m) over every "
              "relation.", "",
              "| log | " + " | ".join(f"from scan {k}" for k in STARTS) + " | median | target |",
              "|---|" + "---|" * (len(STARTS) + 2)]  # fmt: skip
    spread = []
    for name in BENCHMARK:
        means = [next(r for r in starts if r["log"] == name and r["first"] == k)
                 ["translation_error_m"]["mean"] for k in STARTS]  # fmt: skip
        lines.append(
            f"| {name} | "
            + " | ".join(f"{m:.3f}" for m in means)
            + f" | {np.median(means):.3f} | {TARGETS[name]:.3f} |"
        )
        below = sum(m <= TARGETS[name] for m in means)
        spread.append(f"{name} {below} of {len(means)} at or below its target")
    lines += ["", "Over the starts: " + "; ".join(spread) + ". Where a chain starts changes "
              "where its keyframes fall and so every later match a little: the spread is what "
              "one run's mean can say."]  # fmt: skip
    intel = [r["translation_error_m"]["mean"] for r in rows if r["log"] == "Intel"]
    lines += [
        "",
        "Relations: " + ", ".join(f"{n} {relations[n]}" for n in names) + ".",
        "",
        "Why keyframes (measured on FR079 against the filter's trajectory on the map, "
        "`--method localize`, whose heading the map holds): matched to a map of nearby scans "
        "the chained heading drifts. With 10 keyframes 0.2 m / 10 degrees apart it lost "
        "0.49 rad of the log's 48 rad of net turning; on scans simulated at the filter's poses "
        "in the map of the corrected log (1 cm independent noise), 0.07 rad. Pairs of raw "
        "scans matched from the filter's relative pose under-turned by 0.72 % of the turn one "
        "scan apart, 0.66 % three apart, 0.23 % six and 0.14 % twelve apart: the reading here "
        "is that errors the laser repeats from nearly the same pose pull a match towards no "
        "motion, so a map of scans from nearby poses, made anew each scan, drifts. At the "
        "default the heading's drift over the whole log is -0.025 rad (Intel +0.058 of 82 "
        "rad). Not found: what in the laser repeats; the straightness of walls did not "
        "point to an error of the beams' angles. (These figures from scripts not kept; the "
        "table's from this one.)",
        "",
        "The mean of a chained trajectory moves with small changes: Intel's spans "
        f"{min(intel):.3f}-{max(intel):.3f} m over the settings of the table. It is the drift "
        "across loops: at the default as of 2026-12-25 (before the refinement's anchor), "
        "Intel's 830 relations between scans over 3,000 apart held 69 % of the summed error "
        "(mean 0.22 m), its 1,770 within 50 scans 10 % (mean 1.5 cm); the medians "
        "(2-5 cm) barely move.",
    ]
    (ROOT / "docs" / "laser_odometry.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    if not (SHARED / "slam-benchmark").exists():
        raise SystemExit(f"{SHARED / 'slam-benchmark'} not found")
    jobs = [(name, s) for s in SETTINGS for name in [*BENCHMARK, *HELD_OUT]]
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(one, jobs))
        starts = list(pool.map(started, [(n, k) for n in BENCHMARK for k in STARTS]))
    path = ROOT / "docs" / "laser_odometry.json"
    record = {"machine": machine(), "rows": rows, "starts": starts}
    path.write_text(json.dumps(record, indent=1) + "\n")
    report(rows, starts)


if __name__ == "__main__":
    main()
