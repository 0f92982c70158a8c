"""How sharp a nav2 file may be: the blend of the learned file (the translated laser of
:mod:`.export` and the learned alphas) with nav2's default file that still finds the robot from
a global start in nav2 mode, on the recording itself.

The translation makes nav2's factor as sharp as the learned model says the scans are, and the
learned alphas make the motion noise as small as the odometry's, which is what tracking wants.
nav2 has no annealing: a global start puts its 2,000 particles about 0.5 m and several degrees
apart on a large floor, and a factor that sharp gives the one near the robot no more weight
than a lucky one elsewhere, while small motion noise keeps the cloud from spreading off a wrong
place, so the cloud settles there (FR079's second half, files from the one-pass tune of
2026-12-16: the translated field file with the learned alphas found the robot from 0-4 of 10
global starts; nav2's defaults, whose alphas are 0.2, from 10 of 10; the field file blended at
0.1 with its alphas as learned from 4 of 10, and blended at 0.75 laser and alphas alike from
10 of 10; docs/nav2.md has the current tune's). The file is therefore the sharpest of the
blends ``t * learned + (1 - t) * nav2's default``, number by number, laser and alphas,
``t`` in :data:`BLENDS`, that finds the robot (:data:`CONVERGED`) on every one of a few global
starts from the recording's first scan, each with its own seed (the poses ``tune`` tracked are
the reference); where none does, the one that finds it on the most (the sharper on ties).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import presets
from ..grid import OccupancyGrid
from ..scan import ScanLog
from .filter import follow
from .scoring import Nav2Laser

#: The blends tried, sharpest first (1: the learned file). nav2's defaults themselves (0) are
#: not among them: on the Intel log's first half they found the robot from 3 of 3 global starts
#: (the blends at 0.75 and 0.5 from 2) and on its second half they track it 8.7 m off (RMSE;
#: within 0.2 m on 1 % of the updates). The file keeps at least a quarter of what was learned.
BLENDS = (1.0, 0.9, 0.75, 0.5, 0.25)

#: A global start has found the robot when the estimate is within these (m, rad) of the
#: reference on this share of the reference's usable scans in the run's last tenth: it has the
#: robot at the end. How closely it then follows is tracking's measure, not this one (nav2 mode
#: on FR079 is within 0.2 m on about half of the scans even from a tracking start).
CONVERGED = (0.5, 0.25, 0.75)


@dataclass(frozen=True)
class Sharpness:
    """The blend chosen, its laser and alphas, and each blend tried with its global starts
    that found the robot."""

    laser: Nav2Laser
    alphas: dict[str, float]
    blend: float
    candidates: list[dict[str, Any]] = field(default_factory=list)

    def document(self) -> dict[str, Any]:
        """The report: the blend and the candidates (``blend``, ``global_converged``,
        ``global_starts``)."""
        return {"blend": self.blend, "candidates": self.candidates}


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


def choose_sharpness(
    laser: Nav2Laser,
    alphas: dict[str, float],
    log: ScanLog,
    grid: OccupancyGrid,
    usable: np.ndarray,
    starts: int = 3,
    rng: int = 0,
) -> Sharpness:
    """The sharpest blend of ``laser`` and ``alphas`` that finds the robot on all ``starts``
    global starts in nav2 mode along ``log`` (its poses the reference where ``usable``)."""
    assert log.poses is not None
    best, rows = (-1, 0.0), []
    for t in BLENDS:
        doc = blended(laser, t).document() | blended_alphas(alphas, t)
        count = 0
        for seed in range(starts):
            scans, estimates, _ = follow(log, grid, doc, None, rng + seed)
            count += converged(estimates, log.poses[scans], usable[scans])
        rows.append({"blend": t, "global_converged": count, "global_starts": starts})
        if count > best[0]:
            best = (count, t)
        if count == starts:
            break
    t = best[1]
    return Sharpness(blended(laser, t), blended_alphas(alphas, t), t, rows)
