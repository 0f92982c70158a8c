"""How the particle filter adapts: the particle count by KLD sampling ([PR] Table 8.4, Fox
2003), random particles where the fit drops (Augmented MCL, [PR] Table 8.3) or stays below what a
right pose gives (:class:`Relocalization`), and annealed updates that keep a share of the
particles effective (global starts). Departures from [PR] Table 8.2 each say so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from ..errors import InvalidArgumentError


@dataclass(frozen=True)
class KLDSampling:
    """KLD-adaptive particle count (Fox 2003; [PR] Table 8.4): after resampling, as few
    particles as keep the K-L divergence between the sample and the posterior below
    ``epsilon`` with probability ``1 - delta`` (``z`` is its normal quantile), counted over
    histogram bins of ``bin_size`` (m, m, rad), between ``min_particles`` and the filter's
    particle count. Defaults are nav2_amcl's (pf_err 0.05, pf_z 0.99, 0.5 m / 10 deg bins,
    min_particles 500)."""

    epsilon: float = 0.05
    z: float = 2.326
    bin_size: tuple[float, float, float] = (0.5, 0.5, np.radians(10.0))
    min_particles: int = 500

    def count(self, particles: np.ndarray) -> int:
        """The particles to keep of ``particles`` (in random order): the first m of at least
        ``min_particles`` whose bins make the KLD bound at most m (Table 8.4's loop condition)."""
        cells = np.floor(particles / np.asarray(self.bin_size)).astype(np.int64)
        cells -= cells.min(axis=0)
        size = cells.max(axis=0) + 1
        key = (cells[:, 0] * size[1] + cells[:, 1]) * size[2] + cells[:, 2]
        _, first = np.unique(key, return_index=True)
        seen = np.zeros(len(particles), dtype=np.int64)
        seen[first] = 1
        bins = np.cumsum(seen)
        bound = _core.kld_sample_sizes(int(bins[-1]), self.epsilon, self.z)
        m = np.arange(1, len(particles) + 1)
        enough = np.flatnonzero((m >= bound[bins]) & (m >= self.min_particles))
        return int(enough[0]) + 1 if enough.size else len(particles)


@dataclass(frozen=True)
class Relocalization:
    """Sensor resetting on an absolute test of the fit: where the filter's best explanation of
    the scans stays worse than the model says a right pose gives, a ``share`` of the particles
    is redrawn uniformly over the free cells (as in Lenser & Veloso's sensor resetting, and
    Augmented MCL's injections, [PR] Table 8.3). The fit of a scan is the best particle's
    log-likelihood per scored beam, untempered; the test is its median over the last ``window``
    scans against ``threshold`` (nats per beam), after which it waits another window.

    A departure from Table 8.3, whose ratio of a fast to a slow average of the likelihood only
    sees a *drop*: a filter that settles on a wrong place from the start (a corridor of similar
    offices) never sees one. :func:`fit_threshold` calibrates ``threshold`` for a learned model
    on the scans it was learned from."""

    threshold: float
    window: int = 10
    share: float = 0.5

    def __post_init__(self) -> None:
        if not np.isfinite(self.threshold):
            raise InvalidArgumentError(f"threshold: {self.threshold}; expected a finite number")
        if int(self.window) < 1:
            raise InvalidArgumentError(f"window: {self.window}; expected at least 1 scan")
        if not 0.0 < self.share <= 1.0:
            raise InvalidArgumentError(f"share: {self.share}; expected a fraction in (0, 1]")


def annealing_factor(log_weights: np.ndarray, ll: np.ndarray, min_ess: float) -> float:
    """The factor (<= 1) on an update's log-likelihoods ``ll`` that keeps the effective sample
    size at ``min_ess`` of the particles where the full update would leave fewer: the largest
    such, by bisection (adaptive annealing of the likelihood, as in annealed particle filters).
    The update is then p(z | x)^(tempering * factor), a departure from [PR] Table 8.2."""
    target = min_ess * len(ll)

    def ess(f: float) -> float:
        lw = log_weights + f * ll
        w = np.exp(lw - lw.max())
        return float(w.sum() ** 2 / np.dot(w, w))

    if ess(1.0) >= target:
        return 1.0
    low, high = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (low + high)
        if ess(mid) >= target:
            low = mid
        else:
            high = mid
    return low


@dataclass(frozen=True)
class AugmentedMCL:
    """``(alpha_slow, alpha_fast)`` of Augmented MCL ([PR] Table 8.3; nav2's
    recovery_alpha_slow / _fast, e.g. (0.001, 0.1)): short- and long-term averages of the
    measurement likelihood, and at each resampling a share max(0, 1 - w_fast / w_slow) of the
    particles drawn uniformly over the free cells instead. With this package's normalised scan
    log-likelihoods the average swings by tens of nats between scans, so injections come often:
    on FR079's global starts it kept 10,000 particles spread and 3 % of scans within
    (docs/localization.md uses :class:`Relocalization` instead).

    ``nav2``: nav2_amcl's variant (``pf.c``): its w_avg is the weighted sum of the
    likelihoods divided by the particle count (its weights sum to 1 where [PR]'s average
    takes each as 1), and both averages restart from the next scan's after a resampling that
    drew random particles ("to avoid spiraling off into complete randomness")."""

    alpha_slow: float
    alpha_fast: float
    nav2: bool = False

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha_slow < self.alpha_fast <= 1.0:
            raise InvalidArgumentError(
                f"recovery: {(self.alpha_slow, self.alpha_fast)}; expected 0 < alpha_slow < "
                "alpha_fast <= 1"
            )

    def follow(
        self, log_w: tuple[float, float] | None, log_average: float, particles: int
    ) -> tuple[float, float]:
        """Table 8.3 lines 8-10 in log space (the likelihoods of a whole scan overflow):
        w <- w + alpha (w_avg - w) for the slow and the fast average, w_avg the weighted mean
        likelihood ``log_average`` (over nav2's ``particles`` with ``nav2``); ``log_w`` is
        (log w_slow, log w_fast), None before the first update (and after a reset)."""
        if self.nav2:
            log_average -= float(np.log(particles))
        if log_w is None:
            return log_average, log_average

        def step(value: float, alpha: float) -> float:
            return float(np.logaddexp(np.log1p(-alpha) + value, np.log(alpha) + log_average))

        return step(log_w[0], self.alpha_slow), step(log_w[1], self.alpha_fast)

    @staticmethod
    def share(log_w: tuple[float, float] | None) -> float:
        """The share of particles to draw at random: max(0, 1 - w_fast / w_slow)."""
        if log_w is None:
            return 0.0
        return max(0.0, 1.0 - float(np.exp(log_w[1] - log_w[0])))
