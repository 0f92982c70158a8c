"""How sharp a nav2 file may be: the blend of the learned file (the translated laser of
:mod:`.export` and the learned alphas) with nav2's default file that still finds the robot from
global starts in nav2 mode, on the recording itself.

The translation makes nav2's factor as sharp as the learned model says the scans are, and the
learned alphas make the motion noise as small as the odometry's, which is what tracking wants.
nav2 has no annealing: a global start puts its 2,000 particles about 0.5 m and several degrees
apart on a large floor, and a factor that sharp gives the one near the robot no more weight
than a lucky one elsewhere, while small motion noise keeps the cloud from spreading off a wrong
place, so the cloud settles there (FR079's second half, files from the one-pass tune of
2026-12-16: the translated field file with the learned alphas found the robot from 0-4 of 10
global starts; nav2's defaults, whose alphas are 0.2, from 10 of 10).

The two halves of the file do different things (docs/nav2_blends.md, FR079): the alphas carry
the tracking (with nav2's own laser, the learned alphas at three quarters take the RMSE from
107 cm to 24 cm; the learned laser gains at most 4 cm more), and the laser's share is what costs
global starts. So the laser and the alphas are blended by separate shares,
``t * learned + (1 - t) * nav2's default`` number by number: the check walks the alphas'
shares :data:`ALPHA_SHARES`, the most learned first, and at each the laser's
:data:`LASER_SHARES`, the sharpest first, and takes the first pair that finds the robot
(:data:`CONVERGED`) from as many of its global starts as nav2's default file does on the same
starts and seeds (and from one at least); where none does, the pair that finds it from the most
(the first in the walk on ties). The bar is nav2's defaults, not every start: some places of a
recording are not found from a global start with any file in a window's time (FR079's first
half: nav2's defaults found the robot from 3 of 12 windows, the learned alphas at three
quarters with nav2's laser from 5). The starts are spread along the recording, each a window
of :data:`WINDOW` nav2 updates with its own seed (the poses ``tune`` tracked the reference):
one start at the recording's first scan tests one place.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import presets
from ..grid import OccupancyGrid
from ..learning import motion_steps
from ..scan import ScanLog
from .filter import follow
from .scoring import Nav2Laser

#: The shares of the learned alphas tried, the most first. Below a quarter the file is nav2's
#: alphas (0.2), which on the Intel log's second half track it 8.7 m off (RMSE; within 0.2 m on
#: 1 % of the updates): the file keeps at least a quarter of the learned motion noise.
ALPHA_SHARES = (1.0, 0.75, 0.5, 0.25)

#: The shares of the learned laser tried at each alpha share, the sharpest first; 0 is nav2's
#: default laser, which FR079's global starts can need (docs/nav2_blends.md's row 0 is the only
#: one with 10 of 10 at the learned alphas' three quarters).
LASER_SHARES = (1.0, 0.75, 0.5, 0.25, 0.0)

#: nav2 updates a global start runs for: from a global start nav2 mode found the robot after
#: 20-160 updates on FR079's second half in all but 2 of 30 runs that did (docs/nav2.json).
WINDOW = 300

#: A global start has found the robot when the estimate is within these (m, rad) of the
#: reference on this share of the reference's usable scans in the run's last tenth: it has the
#: robot at the end. How closely it then follows is tracking's measure, not this one (nav2 mode
#: on FR079 is within 0.2 m on about half of the scans even from a tracking start).
CONVERGED = (0.5, 0.25, 0.75)


@dataclass(frozen=True)
class Sharpness:
    """The shares chosen (the learned laser's and the learned alphas'), the file's laser and
    alphas at them, how many global starts nav2's defaults found the robot from, and each pair
    tried with its count."""

    laser: Nav2Laser
    alphas: dict[str, float]
    laser_share: float
    alpha_share: float
    defaults_converged: int
    global_starts: int
    candidates: list[dict[str, Any]] = field(default_factory=list)

    def document(self) -> dict[str, Any]:
        """The report: the shares, the global starts and how many of them nav2's defaults
        found the robot from, and the candidates (``laser_share``, ``alpha_share``,
        ``global_converged``)."""
        return {
            "laser_share": self.laser_share,
            "alpha_share": self.alpha_share,
            "global_starts": self.global_starts,
            "defaults_converged": self.defaults_converged,
            "candidates": self.candidates,
        }


def blended_alphas(alphas: dict[str, float], t: float) -> dict[str, float]:
    """``t * alphas + (1 - t) * nav2's default`` for each alpha."""
    return {k: t * v + (1 - t) * float(presets.NAV2[k]) for k, v in alphas.items()}


def blended(laser: Nav2Laser, t: float) -> Nav2Laser:
    """``t * laser + (1 - t) * nav2's default`` for each of the model's numbers."""
    defaults = Nav2Laser.from_document(presets.NAV2, laser.laser_model_type)
    keys = [k for k in laser.document() if k != "laser_model_type"]
    return laser.with_values(
        **{k: t * getattr(laser, k) + (1 - t) * getattr(defaults, k) for k in keys}
    )


def converged(estimates: np.ndarray, reference: np.ndarray, usable: np.ndarray) -> bool:
    """Whether ``estimates`` (K, 3) are within :data:`CONVERGED` of ``reference`` on its
    ``usable`` scans of the last tenth."""
    metres, radians, share = CONVERGED
    off = estimates - reference
    turn = np.abs(np.arctan2(np.sin(off[:, 2]), np.cos(off[:, 2])))
    good = (np.hypot(off[:, 0], off[:, 1]) < metres) & (turn < radians)
    late = usable & (np.arange(len(usable)) >= len(usable) - max(len(usable) // 10, 1))
    return bool(late.any() and good[late].mean() >= share)


def start_windows(log: ScanLog, starts: int, window: int = WINDOW) -> list[tuple[int, int]]:
    """``starts`` windows of ``log`` (first scan, one past the last), each ``window`` nav2
    updates long (or the whole log where it has fewer), their first scans spread evenly over
    the updates that leave a whole window after them."""
    full = presets.NAV2
    ends = motion_steps(log, full["update_min_d"], full["update_min_a"])[1]
    scans = np.concatenate([[0], ends]).astype(int)
    if len(scans) <= window:
        return [(0, len(log))] * starts
    firsts = np.linspace(0, len(scans) - 1 - window, starts).round().astype(int)
    return [(int(scans[f]), int(scans[f + window]) + 1) for f in firsts]


def found_from(
    doc: dict[str, Any],
    log: ScanLog,
    grid: OccupancyGrid,
    usable: np.ndarray,
    windows: list[tuple[int, int]],
    rng: int,
) -> int:
    """The global starts in nav2 mode with ``doc``, one a window (seed ``rng`` + its index),
    that found the robot."""
    assert log.poses is not None
    count = 0
    for k, (begin, end) in enumerate(windows):
        part = log.select(np.arange(begin, end))
        scans, estimates, _ = follow(part, grid, doc, None, rng + k)
        count += converged(estimates, log.poses[begin + scans], usable[begin + scans])
    return count


def choose_sharpness(
    laser: Nav2Laser,
    alphas: dict[str, float],
    log: ScanLog,
    grid: OccupancyGrid,
    usable: np.ndarray,
    starts: int = 12,
    rng: int = 0,
) -> Sharpness:
    """The first pair of shares in the walk (alphas, then laser) whose file finds the robot
    from as many of ``starts`` global starts in nav2 mode along ``log`` (its poses the
    reference where ``usable``) as nav2's default file does, and from one at least."""
    windows = start_windows(log, starts)
    defaults = found_from({}, log, grid, usable, windows, rng)
    rows: list[dict[str, Any]] = []
    for s in ALPHA_SHARES:
        for t in LASER_SHARES:
            doc = blended(laser, t).document() | blended_alphas(alphas, s)
            count = found_from(doc, log, grid, usable, windows, rng)
            rows.append({"laser_share": t, "alpha_share": s, "global_converged": count})
            if count >= max(defaults, 1):
                return _chosen(laser, alphas, rows[-1], defaults, starts, rows)
    # max keeps the first of equals: the sharper in the walk.
    best = max(rows, key=lambda row: row["global_converged"])
    return _chosen(laser, alphas, best, defaults, starts, rows)


def _chosen(
    laser: Nav2Laser,
    alphas: dict[str, float],
    row: dict[str, Any],
    defaults: int,
    starts: int,
    rows: list[dict[str, Any]],
) -> Sharpness:
    t, s = row["laser_share"], row["alpha_share"]
    return Sharpness(blended(laser, t), blended_alphas(alphas, s), t, s, defaults, starts, rows)
