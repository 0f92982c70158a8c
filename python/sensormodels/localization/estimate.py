"""The filter's estimate: AMCL's heaviest cluster of particles and its weighted mean, rather
than [PR]'s mean over all particles, which lands between the places of a multimodal cloud (a
global start, or just after random particles were drawn).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..geometry import wrap_angle


def clusters(
    particles: np.ndarray, bin_size: tuple[float, float, float] = (0.5, 0.5, np.radians(10.0))
) -> np.ndarray:
    """A cluster label per particle: the connected groups of occupied histogram bins
    (``bin_size`` m, m, rad; nav2's KLD bins), neighbours in x, y and heading counted (AMCL's
    pf_kdtree_cluster). Headings wrap: the heading bins are cut at an empty one where there is
    one (a cloud occupying every heading bin is cut at -pi)."""
    size = np.asarray(bin_size, dtype=float)
    xy = np.floor(particles[:, :2] / size[:2]).astype(np.int64)
    xy -= xy.min(axis=0)
    turns = int(np.ceil(2 * np.pi / size[2]))
    heading = np.floor((wrap_angle(particles[:, 2]) + np.pi) / size[2]).astype(np.int64) % turns
    empty = np.flatnonzero(np.bincount(heading, minlength=turns) == 0)
    if empty.size:
        heading = (heading - empty[0] - 1) % turns
    occupied = np.zeros((*(xy.max(axis=0) + 1), turns), dtype=bool)
    occupied[xy[:, 0], xy[:, 1], heading] = True
    labels, _ = ndimage.label(occupied, structure=np.ones((3, 3, 3), dtype=bool))
    return labels[xy[:, 0], xy[:, 1], heading]


def weighted_mean(particles: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The weighted mean pose (circular mean of the heading) of ``particles`` with normalised
    weights ``w``, and their (3, 3) covariance about it."""
    theta = np.arctan2(np.sum(w * np.sin(particles[:, 2])), np.sum(w * np.cos(particles[:, 2])))
    mean = np.array([np.sum(w * particles[:, 0]), np.sum(w * particles[:, 1]), theta])
    d = particles - mean
    d[:, 2] = wrap_angle(d[:, 2])
    return mean, (w[:, None] * d).T @ d


def heaviest_cluster_mean(
    particles: np.ndarray, choose: np.ndarray, weigh: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The mean and covariance of the heaviest cluster of ``particles``, the cluster chosen by
    the log weights ``choose`` and its mean taken under the log weights ``weigh`` (see
    :meth:`~sensormodels.localization.MonteCarloLocalization.estimate` for why they differ)."""
    labels = clusters(particles)
    mass = np.bincount(labels, weights=np.exp(choose - choose.max()))
    best = labels == np.argmax(mass)
    w = np.exp(weigh[best] - weigh[best].max())
    return weighted_mean(particles[best], w / w.sum())
