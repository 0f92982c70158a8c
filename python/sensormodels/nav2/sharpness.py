"""How sharp a nav2 file may be: the blend of the learned file (the translated laser of
:mod:`.export` and the learned alphas) with nav2's default file, chosen by tracking in nav2
mode on the recording itself.

The translation makes nav2's factor as sharp as the learned model says the scans are, and the
learned alphas make the motion noise as small as the odometry's. A file that sharp finds the
robot from a global start less often than nav2's defaults: nav2 has no annealing, a global start
puts its 2,000 particles about 0.5 m and several degrees apart on a large floor, and a sharp
factor with small motion noise lets the cloud settle on the first place that fits and never
spread off it (docs/nav2_blends.md, FR079's second half: the learned alphas lose 5-9 of 10
global starts whatever the laser, nav2's default laser with alphas a quarter of the way back
to nav2's 0.2 loses none). Tracking, on the other hand, is hardly sharper with the learned
numbers than with wider ones: the alphas' share ``s`` and the laser's ``t`` of
``s * learned + (1 - s) * nav2's default`` change FR079's tracking RMSE by a few cm between
s = 0.75 and 1 and for any laser, while s = 0.25 doubles it and nav2's 0.2 (s = 0) quadruples
it; on the Intel log tracking wants the learned alphas nearly as they are.

So the file is the flattest blend that tracks as well as the best: the recording is followed in
nav2 mode from a tracking start at its first tracked pose, a few seeds each, and a blend is
scored by the median share of the confident scans it follows within 0.2 m of the tracked pose.
The alphas' share first (the learned laser, ``s`` in :data:`ALPHAS`), then at the share chosen
the laser's (``t`` in :data:`LASERS`): each time the smallest share scoring at least
:data:`TIE` of the best, since nothing on the recording tells those apart and the flatter finds
the robot from more global starts. A global start on the recording itself was the earlier check
and told nothing on FR079's first half (nav2's defaults found the robot from 2 of 8 starts
there, the blends that find it from 10 of 10 on the second half from 0-1).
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

#: The alphas' shares tried (1: the learned alphas; 0, nav2's 0.2, is not among them: on the
#: Intel log they follow the robot 15 m off).
ALPHAS = (1.0, 0.9, 0.75, 0.5, 0.25)
#: The laser's shares tried (0: nav2's default laser).
LASERS = (1.0, 0.75, 0.5, 0.25, 0.0)
#: A blend tracks as well as the best when its score is at least this share of the best's: three
#: seeds of one blend spread by 1-4 points of the share on FR079's first half where it holds the
#: robot (0.73-0.76 at s = 0.75), more where a seed loses it.
TIE = 0.95
#: Within: this far (m) from the tracked pose.
WITHIN = 0.2


@dataclass(frozen=True)
class Sharpness:
    """The blend chosen (the laser's share and the alphas'), its laser and alphas, and each
    blend tried with its score."""

    laser: Nav2Laser
    alphas: dict[str, float]
    laser_share: float
    alphas_share: float
    candidates: list[dict[str, Any]] = field(default_factory=list)

    def document(self) -> dict[str, Any]:
        """The report: the shares chosen and the candidates (``laser``, ``alphas``, ``within``:
        each seed's share of the confident scans followed within :data:`WITHIN`)."""
        return {
            "laser": self.laser_share,
            "alphas": self.alphas_share,
            "candidates": self.candidates,
        }


def blended_alphas(alphas: dict[str, float], s: float) -> dict[str, float]:
    """``s * alphas + (1 - s) * nav2's default`` for each alpha."""
    return {k: s * v + (1 - s) * float(presets.NAV2[k]) for k, v in alphas.items()}


def blended(laser: Nav2Laser, t: float) -> Nav2Laser:
    """``t * laser + (1 - t) * nav2's default`` for each of the model's numbers."""
    defaults = Nav2Laser.from_document(presets.NAV2, laser.laser_model_type)
    keys = [k for k in laser.document() if k != "laser_model_type"]
    return laser.with_values(
        **{k: t * getattr(laser, k) + (1 - t) * getattr(defaults, k) for k in keys}
    )


def within_share(estimates: np.ndarray, reference: np.ndarray, usable: np.ndarray) -> float:
    """The share of the ``usable`` scans where ``estimates`` (K, 3) are within
    :data:`WITHIN` of ``reference``."""
    near = np.hypot(*(estimates[:, :2] - reference[:, :2]).T) < WITHIN
    return float(near[usable].mean()) if usable.any() else 0.0


def flattest(scores: dict[float, float]) -> float:
    """The smallest share whose score is at least :data:`TIE` of the best."""
    best = max(scores.values())
    return min(share for share, score in scores.items() if score >= TIE * best)


def choose_sharpness(
    laser: Nav2Laser,
    alphas: dict[str, float],
    log: ScanLog,
    grid: OccupancyGrid,
    usable: np.ndarray,
    seeds: int = 3,
    rng: int = 0,
) -> Sharpness:
    """The flattest blend of ``laser`` and ``alphas`` that follows ``log`` (its poses the
    reference where ``usable``) in nav2 mode as well as the best, ``seeds`` runs each."""
    assert log.poses is not None
    poses = log.poses
    rows: list[dict[str, Any]] = []

    def score(t: float, s: float) -> float:
        done = next((r for r in rows if (r["laser"], r["alphas"]) == (t, s)), None)
        if done is None:
            doc = blended(laser, t).document() | blended_alphas(alphas, s)
            shares = []
            for seed in range(seeds):
                scans, estimates, _ = follow(log, grid, doc, poses[0], rng + seed)
                shares.append(within_share(estimates, poses[scans], usable[scans]))
            done = {"laser": t, "alphas": s, "within": shares}
            rows.append(done)
        return float(np.median(done["within"]))

    s = flattest({s: score(1.0, s) for s in ALPHAS})
    t = flattest({t: score(t, s) for t in LASERS})
    return Sharpness(blended(laser, t), blended_alphas(alphas, s), t, s, rows)
