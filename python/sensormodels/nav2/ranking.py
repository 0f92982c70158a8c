"""What nav2 scores, computed once for a set of candidate poses per scan: the reference pose and
poses perturbed around it. The nav2 scorings of :mod:`.scoring` then cost only arithmetic, so a
parameter search can evaluate them thousands of times.

A scan's ranking asks how much of nav2's weight the reference pose gets against its
neighbours: ``share = f(ref) / sum_c f(c)`` with f nav2's factor. In a filter whose particles
sit at those candidates this is the reference's posterior weight after the update, so its mean
log (:meth:`RankingSet.mean_log_share`) is the objective :func:`~.export.translate` maximises;
:meth:`RankingSet.first_share` and :meth:`RankingSet.pairwise_share` count the scans where the
reference scores highest and the pairs it wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from ..grid import OccupancyGrid
from ..learning import require_poses
from ..scan import ScanLog
from .laser_model import Nav2LaserModel
from .scoring import BeamQuantities, Nav2Laser

#: The perturbations of a ranking: (count, metres, radians): Gaussian offsets of the reference.
NEAR = ((20, 0.05, 0.03),)


@dataclass(frozen=True)
class RankingSet:
    """Scans with their candidate poses (``poses`` (S, C, 3), candidate 0 the reference) and
    what nav2 scores there."""

    poses: np.ndarray
    beams: BeamQuantities

    def log_shares(self, laser: Nav2Laser) -> np.ndarray:
        """log of the reference's share of nav2's weight, per scan."""
        f = laser.log_factor(self.beams)
        out: np.ndarray = f[:, 0] - logsumexp(f, axis=1)
        return out

    def mean_log_share(self, laser: Nav2Laser) -> float:
        return float(np.mean(self.log_shares(laser)))

    def pairwise_share(self, laser: Nav2Laser) -> float:
        """The share of (reference, perturbed) pairs where the reference scores higher."""
        f = laser.log_factor(self.beams)
        return float(np.mean(f[:, :1] > f[:, 1:]))

    def first_share(self, laser: Nav2Laser) -> float:
        """The share of scans where the reference scores strictly above every other pose."""
        f = laser.log_factor(self.beams)
        return float(np.mean(f[:, 0] > f[:, 1:].max(axis=1)))


def ranking_set(
    log: ScanLog,
    grid: OccupancyGrid,
    scans: np.ndarray,
    kind: str,
    poses: np.ndarray | None = None,
    perturbations: tuple[tuple[int, float, float], ...] = NEAR,
    max_beams: int = 60,
    rng: int | np.random.Generator = 0,
) -> RankingSet:
    """The ranking of ``scans`` of ``log`` on ``grid`` for nav2 model ``kind``: each scan's
    reference pose (``poses``, default the log's) and ``perturbations`` around it, nav2's beams
    of ``max_beams``."""
    gen = np.random.default_rng(rng)
    reference = (require_poses(log) if poses is None else np.asarray(poses, float))[scans]
    offsets = [np.zeros((len(scans), 1, 3))]
    for count, metres, radians in perturbations:
        offsets.append(gen.standard_normal((len(scans), count, 3)) * [metres, metres, radians])
    candidates = reference[:, None, :] + np.concatenate(offsets, axis=1)
    model = Nav2LaserModel(Nav2Laser(kind, 0.5, 0.5, 0.2), grid, log.range_max)
    each = [
        model.quantities(log.scan(k), c, log.sensor_pose, max_beams)
        for k, c in zip(scans, candidates, strict=True)
    ]
    return RankingSet(
        candidates,
        BeamQuantities(
            np.stack([q.z for q in each]),
            np.stack([q.z_star for q in each]),
            np.stack([q.distance for q in each]),
            log.range_max,
        ),
    )
