"""Monte Carlo localization ([PR] Table 8.2, ``MCL``) on the project's models.

Particles are moved by the odometry or the velocity motion model ([PR] Tables 5.6, 5.3),
weighted by a range model (the beam model with a ray caster, or the likelihood field) in log
space, and resampled by low-variance resampling ([PR] Table 4.4) when the effective sample size
drops below a fraction of the particle count (resampling only then, a common refinement of
Table 8.2, which resamples every step). Options: the particle count adapting by KLD sampling
([PR] Table 8.4, Fox 2003, drawn at resampling as AMCL does it); random particles injected when
the fit drops (Augmented MCL, [PR] Table 8.3) or stays below what the model gives at right
poses (:class:`Relocalization`); updates annealed to keep a share of the particles effective
(global starts). The estimate is the heaviest cluster's mean (as AMCL reports it). Sampling,
scoring and resampling run in the Rust core with the GIL released; this class keeps the
particles and the bookkeeping. :func:`run_localization` runs a filter along a log and scores
it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import logsumexp

from . import _core
from ._validation import as_pose
from .errors import InvalidArgumentError
from .geometry import wrap_angle
from .grid import CellState, OccupancyGrid
from .learning import NAV2_DEFAULTS
from .models.beam import BeamModel
from .models.likelihood_field import LikelihoodFieldModel
from .models.motion_odometry import OdometryMotionModel
from .models.motion_velocity import VelocityMotionModel


def low_variance_resample(
    weights: np.ndarray, rng: np.random.Generator, count: int | None = None
) -> np.ndarray:
    """Indices of ``count`` (default: as many as weights) particles drawn by [PR] Table 4.4:
    one random offset r in [0, 1/M), then the particles under r + m / M on the cumulative
    weights. Each particle is drawn M w_i times in expectation, with less variance than M
    independent draws."""
    w = np.ascontiguousarray(weights, dtype=float)
    return _core.low_variance_resample(w, float(rng.uniform()), int(count or w.size))


def score_scan(
    model: Any,
    scan: Any,
    poses: np.ndarray,
    caster: Any,
    sensor_pose: np.ndarray,
    max_beams: int | None,
    tempering: float = 1.0,
) -> tuple[np.ndarray, dict[str, int]]:
    """log p(scan | pose, map)^tempering for each pose under the beam model (with ``caster``)
    or the likelihood field, on ``max_beams`` beams, with the counts of scored beams."""
    if isinstance(model, BeamModel):
        return model.log_likelihood(
            scan,
            poses,
            caster,
            sensor_pose,
            tempering=tempering,
            max_beams=max_beams,
            return_counts=True,
        )
    return model.log_likelihood(scan, poses, sensor_pose, max_beams, tempering, return_counts=True)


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


class MonteCarloLocalization:
    """A particle filter over robot poses on ``grid``.

    Parameters
    ----------
    grid : the map.
    sensor_model : a :class:`LikelihoodFieldModel`, or a :class:`BeamModel` (then ``caster``,
        a :class:`~sensormodels.RayCaster` on the grid, casts z*).
    motion_model : an :class:`OdometryMotionModel` (``predict`` takes odometry motions) or a
        :class:`VelocityMotionModel` (``predict`` takes controls (v, w, dt)).
    n_particles : int, >= 1.
    sensor_pose : the laser's mounting pose on the robot.
    max_beams, tempering : passed to the sensor model's log_likelihood (AMCL's max_beams).
    resample_threshold : resample when the effective sample size falls below this fraction of
        the particle count.
    kld : a :class:`KLDSampling` to adapt the particle count at each resampling
        (``n_particles`` is then the most), or None for a fixed count.
    min_ess : adaptive annealing: where an update would leave an effective sample size below
        this fraction of the particles, its log-likelihoods are scaled down (the largest factor
        that keeps it there), so that a spread-out cloud is not collapsed by one scan onto a
        wrong place (global starts); None for plain updates. A departure from [PR] Table 8.2
        (the update is p(z | x)^(tempering * factor)); the factor is ``applied_tempering``.
    recovery : ``(alpha_slow, alpha_fast)`` of Augmented MCL ([PR] Table 8.3; nav2's
        recovery_alpha_slow / _fast, e.g. (0.001, 0.1)): short- and long-term averages of the
        measurement likelihood, and at each resampling a share max(0, 1 - w_fast / w_slow) of
        the particles drawn uniformly over the free cells instead; None (nav2's default 0, 0)
        for none. With this package's normalised scan log-likelihoods the average swings by
        tens of nats between scans, so injections come often: on FR079's global starts it
        kept 10,000 particles spread and 3 % of scans within (docs/localization.md uses
        ``relocalize`` instead).
    relocalize : a :class:`Relocalization` (random particles where the fit stays below what the
        model gives at right poses), or None.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        sensor_model: Any,
        motion_model: OdometryMotionModel,
        n_particles: int,
        caster: Any = None,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int | None = 60,
        tempering: float = 1.0,
        resample_threshold: float = 0.5,
        seed: int | None = None,
        kld: KLDSampling | None = None,
        recovery: tuple[float, float] | None = None,
        min_ess: float | None = None,
        relocalize: Relocalization | None = None,
    ) -> None:
        if int(n_particles) < 1:
            raise InvalidArgumentError(f"n_particles: {n_particles}; expected at least 1")
        if isinstance(sensor_model, BeamModel) and caster is None:
            raise InvalidArgumentError("caster: the beam model needs a RayCaster on the grid")
        if not isinstance(sensor_model, BeamModel | LikelihoodFieldModel):
            raise InvalidArgumentError(
                f"sensor_model: expected a BeamModel or a LikelihoodFieldModel, got "
                f"{type(sensor_model).__name__}"
            )
        if not isinstance(motion_model, OdometryMotionModel | VelocityMotionModel):
            raise InvalidArgumentError(
                "motion_model: expected an OdometryMotionModel or a VelocityMotionModel"
            )
        if not 0.0 <= resample_threshold <= 1.0:
            raise InvalidArgumentError(
                f"resample_threshold: {resample_threshold}; expected a fraction in [0, 1]"
            )
        self.grid = grid
        self.sensor_model = sensor_model
        self.motion_model = motion_model
        self.caster = caster
        self.n = int(n_particles)
        self.sensor_pose = as_pose("sensor_pose", sensor_pose)
        self.max_beams = max_beams
        self.tempering = float(tempering)
        self.resample_threshold = float(resample_threshold)
        self.kld = kld
        if recovery is not None and not 0.0 < recovery[0] < recovery[1] <= 1.0:
            raise InvalidArgumentError(
                f"recovery: {recovery}; expected 0 < alpha_slow < alpha_fast <= 1"
            )
        self.recovery = recovery
        if min_ess is not None and not 0.0 < min_ess < 1.0:
            raise InvalidArgumentError(f"min_ess: {min_ess}; expected a fraction in (0, 1)")
        self.min_ess = min_ess
        self.relocalize = relocalize
        self.fits: list[float] = []
        self.relocalized = 0
        self.applied_tempering = self.tempering
        # log w_slow and log w_fast of Table 8.3 (None until the first update sets them).
        self.log_w_slow: float | None = None
        self.log_w_fast: float | None = None
        self.rng = np.random.default_rng(seed)
        self.particles = np.zeros((self.n, 3))
        self.log_weights = np.full(self.n, -np.log(self.n))
        self.resampled = 0
        self._posterior: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def initialize_global(self) -> None:
        """Particles uniform over the free cells (uniform position within a cell, any heading)."""
        self.particles = self.uniform_poses(self.n)
        self.log_weights = np.full(self.n, -np.log(self.n))
        self._posterior = None

    def uniform_poses(self, n: int) -> np.ndarray:
        """``n`` poses uniform over the free cells."""
        free = np.argwhere(self.grid.state == CellState.FREE)
        if free.size == 0:
            raise InvalidArgumentError("grid: no free cells to spread particles over")
        pick = free[self.rng.integers(0, len(free), n)]
        x0, y0, _ = self.grid.origin
        res = self.grid.resolution
        return np.column_stack(
            [
                x0 + (pick[:, 1] + self.rng.uniform(0, 1, n)) * res,
                y0 + (pick[:, 0] + self.rng.uniform(0, 1, n)) * res,
                self.rng.uniform(-np.pi, np.pi, n),
            ]
        )

    def initialize(self, pose: npt.ArrayLike, covariance: npt.ArrayLike) -> None:
        """Particles drawn from a Gaussian around ``pose`` (tracking)."""
        mean = as_pose("pose", pose)
        cov = np.asarray(covariance, dtype=float)
        if cov.shape != (3, 3):
            raise InvalidArgumentError(f"covariance: expected (3, 3), got {cov.shape}")
        self.particles = self.rng.multivariate_normal(mean, cov, self.n)
        self.particles[:, 2] = wrap_angle(self.particles[:, 2])
        self.log_weights = np.full(self.n, -np.log(self.n))
        self._posterior = None

    def predict(self, motion: npt.ArrayLike) -> None:
        """Move every particle with the motion model's noise: by the odometry ``motion``
        (dx, dy, dtheta) in the robot frame, or, with the velocity model, by the control
        (v, w, dt). A NaN motion (no odometry for this step) is an error."""
        m = np.asarray(motion, dtype=float)
        what = (
            "(v, w, dt)"
            if isinstance(self.motion_model, VelocityMotionModel)
            else "(dx, dy, dtheta)"
        )
        if m.shape != (3,) or not np.isfinite(m).all():
            raise InvalidArgumentError(f"motion: {m}; expected a finite {what}")
        self._posterior = None
        if isinstance(self.motion_model, VelocityMotionModel):
            self.particles = self.motion_model.sample(self.particles, m[:2], m[2], self.rng)
        else:
            self.particles = self.motion_model.sample(self.particles, m, self.rng)

    def update(self, scan: Any) -> None:
        """Weight the particles by p(scan | particle, map) and resample if the weights have
        degenerated. A scan with nothing to score (every beam max-range) leaves them as they are."""
        ll, counts = score_scan(
            self.sensor_model,
            scan,
            self.particles,
            self.caster,
            self.sensor_pose,
            self.max_beams,
            self.tempering,
        )
        ll = np.where(np.isfinite(ll), ll, -np.inf)
        if counts["scored"] == 0 or np.all(ll == -np.inf):
            return
        fit = float(ll.max()) / (self.tempering * counts["scored"])
        if self.recovery is not None:
            # The fit of the scan as scored, before any annealing changes its scale.
            self._track_likelihood(float(logsumexp(self.log_weights + ll)))
        full = self.log_weights + ll
        if self.min_ess is not None:
            ll = ll * self._annealing(ll)
        self.log_weights = self.log_weights + ll
        # What estimate() reports from: this scan's weights, annealed and not, before resampling.
        self._posterior = (self.particles.copy(), self.log_weights.copy(), full)
        w = self.weights
        self.log_weights = np.log(np.maximum(w, 1e-300))
        if 1.0 / np.dot(w, w) < self.resample_threshold * len(w):
            self.resample()
        if self.relocalize is not None:
            self._test_fit(fit)

    def _test_fit(self, fit: float) -> None:
        """Record the scan's fit; where the last window's median is below the threshold,
        resample to the full count and redraw a share of the particles uniformly."""
        assert self.relocalize is not None
        self.fits.append(fit)
        window = self.fits[-self.relocalize.window :]
        if len(window) < self.relocalize.window or np.median(window) >= self.relocalize.threshold:
            return
        keep = self.particles[low_variance_resample(self.weights, self.rng, self.n)]
        fresh = self.rng.random(self.n) < self.relocalize.share
        keep[fresh] = self.uniform_poses(int(fresh.sum()))
        self.particles = keep
        self.log_weights = np.full(self.n, -np.log(self.n))
        self.fits = []
        self.relocalized += 1

    def _annealing(self, ll: np.ndarray) -> float:
        """The factor (<= 1) on this update's log-likelihoods that keeps the effective sample
        size at ``min_ess`` of the particles where the full update would leave fewer: the
        largest such, by bisection (adaptive annealing of the likelihood, as in annealed
        particle filters). The update is then p(z | x)^(tempering * factor)."""
        assert self.min_ess is not None
        target = self.min_ess * len(ll)

        def ess(f: float) -> float:
            lw = self.log_weights + f * ll
            w = np.exp(lw - lw.max())
            return float(w.sum() ** 2 / np.dot(w, w))

        if ess(1.0) >= target:
            self.applied_tempering = self.tempering
            return 1.0
        low, high = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (low + high)
            if ess(mid) >= target:
                low = mid
            else:
                high = mid
        self.applied_tempering = self.tempering * low
        return low

    def _track_likelihood(self, log_average: float) -> None:
        """Table 8.3 lines 8-10 in log space (the likelihoods of a whole scan overflow):
        w <- w + alpha (w_avg - w) for the slow and the fast average."""
        assert self.recovery is not None
        slow, fast = self.recovery

        def follow(log_w: float | None, alpha: float) -> float:
            if log_w is None:
                return log_average
            return float(np.logaddexp(np.log1p(-alpha) + log_w, np.log(alpha) + log_average))

        self.log_w_slow = follow(self.log_w_slow, slow)
        self.log_w_fast = follow(self.log_w_fast, fast)

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (from the log weights, scaled by their largest)."""
        w = np.exp(self.log_weights - self.log_weights.max())
        return w / w.sum()

    @property
    def effective_sample_size(self) -> float:
        """1 / sum w_i^2."""
        w = self.weights
        return float(1.0 / np.dot(w, w))

    def resample(self) -> None:
        """Low-variance resampling; the weights become uniform. With KLD sampling the draw is
        of ``n_particles`` in random order, of which the KLD bound keeps the first m."""
        idx = low_variance_resample(self.weights, self.rng, self.n)
        if self.kld is not None:
            idx = self.rng.permutation(idx)
            idx = idx[: self.kld.count(self.particles[idx])]
        self.particles = self.particles[idx]
        if self.log_w_fast is not None and self.log_w_slow is not None:
            share = max(0.0, 1.0 - np.exp(self.log_w_fast - self.log_w_slow))
            fresh = self.rng.random(len(idx)) < share
            self.particles[fresh] = self.uniform_poses(int(fresh.sum()))
        self.log_weights = np.full(len(idx), -np.log(len(idx)))
        self.resampled += 1

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The pose estimate and its (3, 3) covariance: the weighted mean (circular mean of the
        heading) of the heaviest cluster of particles, as AMCL reports it, rather than [PR]'s
        mean over all particles, which lands between the places of a multimodal cloud (a
        global start, or just after random particles were drawn).

        Right after an annealed update (``min_ess``) the cluster is chosen by the annealed
        weights, and its mean taken under the scan's full posterior: annealing keeps the cloud
        wide for the next scans, the estimate need not be (in a wide cloud the annealed mean
        sat 0.3-0.45 m off on the Intel log where the scan's best particles were near the
        reference), while choosing the place by the full posterior let one scan pull the
        estimate to freshly drawn particles that happened to fit it (FR079)."""
        particles, annealed, full = self._posterior or (
            self.particles,
            self.log_weights,
            self.log_weights,
        )
        labels = clusters(particles)
        mass = np.bincount(labels, weights=np.exp(annealed - annealed.max()))
        best = labels == np.argmax(mass)
        w = np.exp(full[best] - full[best].max())
        return weighted_mean(particles[best], w / w.sum())


def clusters(
    particles: np.ndarray, bin_size: tuple[float, float, float] = (0.5, 0.5, np.radians(10.0))
) -> np.ndarray:
    """A cluster label per particle: the connected groups of occupied histogram bins
    (``bin_size`` m, m, rad; nav2's KLD bins), neighbours in x, y and heading counted (AMCL's
    pf_kdtree_cluster). Headings wrap: the heading bins are cut at an empty one where there is
    one (a cloud occupying every heading bin is cut at -pi)."""
    from scipy import ndimage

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


#: The filter's settings when the caller gives none: the likelihood field of [PR] Table 6.3 at
#: sigma 0.1 m; motion noise for logs of ~1 m between scans (the embedded Intel log: odometry off
#: by a median 5 cm and 0.045 rad a step); every beam, tempered to 0.15 (about 27 independent
#: beams of 180) against the correlation of neighbouring beams; max_beams 0 means every beam.
DEFAULTS: dict[str, float] = {
    "z_hit": 0.9,
    "z_rand": 0.1,
    "sigma_hit": 0.1,
    "laser_likelihood_max_dist": 1.0,
    "alpha1": 0.1,
    "alpha2": 0.005,
    "alpha3": 0.01,
    "alpha4": 0.01,
    "max_beams": 0,
    "tempering": 0.15,
}

#: nav2_amcl's defaults (nav2_amcl/src/amcl_node.cpp, declare_parameter): the beam and field
#: weights of :data:`sensormodels.learning.NAV2_DEFAULTS`, its field distance, odometry noise and
#: beam count, with no tempering (nav2 has none).
NAV2: dict[str, float] = NAV2_DEFAULTS | {
    "laser_likelihood_max_dist": 2.0,
    "alpha1": 0.2,
    "alpha2": 0.2,
    "alpha3": 0.2,
    "alpha4": 0.2,
    "max_beams": 60,
    "tempering": 1.0,
}

#: Settings for a global start (the demo, docs/localization.py): odometry noise wide enough to
#: find the robot anywhere; 90 beams tempered to 0.2 (the weight of 18 independent beams).
#: 60 beams at 0.3 lost the robot along the Intel log's last corridor on most seeds (0.5-0.9 m
#: for a few scans; median RMSE after first within 4.6 cm, 3 of 10 seeds above 5 cm); 90 beams
#: 4.1 cm, 2 above.
GLOBAL_START: dict[str, float] = {
    "alpha1": 0.1,
    "alpha2": 0.05,
    "alpha3": 0.1,
    "alpha4": 0.05,
    "max_beams": 90,
    "tempering": 0.2,
}

#: KLD sampling for a global start: nav2's, but never fewer than 3,000 particles (nav2: 500).
#: Annealing keeps the cloud about 2 m long in the Intel log's last corridor (1 m between
#: scans), and the 1,500 particles KLD then keeps sample the scan's narrow peak too sparsely:
#: on seed 5 the best of them sat 0.68 m ahead of the reference at the last scan. With 3,000,
#: 3 of 3 seeds tried stayed within to the end, against 1 of 3 with 500.
GLOBAL_KLD = KLDSampling(min_particles=3000)


def sensor_model(
    model: str, grid: OccupancyGrid, params: dict[str, float], max_range: float
) -> tuple[Any, Any]:
    """The range model named ``model`` on ``grid`` from nav2-named ``params`` (missing ones from
    :data:`DEFAULTS`, or the beam weights from nav2's), with its caster (None for the field)."""
    from .learning import model_from_params
    from .raycast import RayCaster

    p = {**DEFAULTS, **params}
    if model == "likelihood-field":
        field = LikelihoodFieldModel(
            grid,
            p["z_hit"],
            p["z_rand"],
            p["sigma_hit"],
            max_range,
            p["laser_likelihood_max_dist"],
            normalize=True,
        )
        return field, None
    if model == "beam":
        beam = model_from_params({**NAV2_DEFAULTS, **params}, max_range)
        return beam, RayCaster(grid, "marching", max_range=max_range)
    raise InvalidArgumentError(f"model: {model!r}; expected 'likelihood-field' or 'beam'")


def fit_threshold(
    log: Any,
    grid: OccupancyGrid,
    model: str = "beam",
    params: dict[str, float] | None = None,
    quantile: float = 0.01,
) -> float:
    """A :class:`Relocalization` threshold: the ``quantile`` over ``log``'s scans of the fit a
    filter with ``model`` and ``params`` (as :func:`run_localization` takes them) sees at the
    reference poses, the log-likelihood per scored beam of ``max_beams`` beams. For a learned
    model, pass the scans it was learned from (they carry the reference poses already used)."""
    from .learning import require_poses

    if not 0.0 < quantile < 1.0:
        raise InvalidArgumentError(f"quantile: {quantile}; expected a fraction in (0, 1)")
    poses = require_poses(log)
    p = {**DEFAULTS, **(params or {})}
    sensor, caster = sensor_model(model, grid, p, log.range_max)
    beams = int(p["max_beams"]) or None
    fits = []
    for k in range(len(log)):
        scan = log.scan(k)
        ll, counts = score_scan(sensor, scan, poses[k][None], caster, log.sensor_pose, beams)
        if counts["scored"] > 0:
            fits.append(float(ll[0]) / counts["scored"])
    if not fits:
        raise InvalidArgumentError(f"{log.source}: no scan with a beam to score")
    return float(np.quantile(fits, quantile))


#: The refinement's correlative search window (m, rad) around the particles' mean before
#: Gauss-Newton: +-0.2 m slid along a corridor where the cloud is long (0.26-0.4 m off on the
#: Intel log's last scans); without a search, a tracked cloud 13 cm off stayed 13 cm off.
REFINE = (0.1, 0.05)


def refined(matcher: Any, scan: Any, mean: np.ndarray, sensor_pose: np.ndarray) -> np.ndarray:
    """The particles' mean moved to the likelihood field's mode near it."""
    return matcher.match(scan, mean, sensor_pose, REFINE[0], REFINE[1]).pose


def refiner(grid: OccupancyGrid, max_range: float) -> Any:
    """The scan matcher that refines a filter's estimate ([PR]'s mean of the particles) to the
    likelihood field's mode near it (correlative search in :data:`REFINE`, then Gauss-Newton),
    on a field of sigma 0.05 m."""
    from .matching import ScanMatcher

    return ScanMatcher(LikelihoodFieldModel(grid, 0.9, 0.1, 0.05, max_range, 1.0))


def run_localization(
    log: Any,
    grid: OccupancyGrid,
    model: str = "likelihood-field",
    params: dict[str, float] | None = None,
    particles: int = 5000,
    global_start: bool = False,
    seed: int = 0,
    progress: Any = None,
    refine: bool = True,
    kld: KLDSampling | None = None,
    on_step: Any = None,
    recovery: tuple[float, float] | None = None,
    min_ess: float | None = None,
    relocalize: Relocalization | None = None,
) -> tuple[dict[str, Any], np.ndarray]:
    """Localize along ``log`` on ``grid`` from its raw odometry, scored against its reference
    poses (which the filter never sees): converged = within 0.2 m and 0.1 rad of the reference
    and staying there to the end. Tracking starts from a Gaussian (0.1 m, 0.05 rad) around the
    first reference pose; ``global_start`` spreads the particles over the free cells.
    ``params`` are nav2-named (``alpha1`` .. ``alpha4``, ``z_hit``, ``sigma_hit``,
    ``laser_likelihood_max_dist``, ``max_beams``, ...; :data:`DEFAULTS` fills the rest, and
    :data:`NAV2` is nav2's set) plus ``tempering``. ``refine`` reports each estimate refined by
    :func:`refiner` (the particles are left as they are). ``on_step(k, mcl, estimate)`` is
    called after each scan (for animations). Returns the scores and the (M, 3) estimates."""
    import time

    from .learning import require_poses

    reference = require_poses(log)
    if log.odometry_end is None:
        raise InvalidArgumentError(f"{log.source}: no odometry to drive the filter")
    motion = log.odometry_motion()
    p = {**DEFAULTS, **(params or {})}
    sensor, caster = sensor_model(model, grid, p, log.range_max)
    x, y = grid.extent[:2], grid.extent[2:]
    inside = (reference[:, 0] >= x[0]) & (reference[:, 0] <= x[1])
    inside &= (reference[:, 1] >= y[0]) & (reference[:, 1] <= y[1])
    if not inside.all():
        raise InvalidArgumentError(
            f"map: {int((~inside).sum())} of the log's {len(log)} poses lie outside it"
        )
    alphas = [p[f"alpha{k}"] for k in range(1, 5)]
    mcl = MonteCarloLocalization(
        grid,
        sensor,
        OdometryMotionModel(*alphas),
        particles,
        caster=caster,
        sensor_pose=log.sensor_pose,
        max_beams=int(p["max_beams"]) or None,
        tempering=p["tempering"],
        seed=seed,
        kld=kld,
        recovery=recovery,
        min_ess=min_ess,
        relocalize=relocalize,
    )
    if global_start:
        mcl.initialize_global()
    else:
        mcl.initialize(reference[0], np.diag([0.1, 0.1, 0.05]) ** 2)
    matcher = refiner(grid, log.range_max) if refine else None
    estimates, counts, seconds = [], [], 0.0
    for k in range(len(log)):
        start = time.perf_counter()
        if k > 0 and np.isfinite(motion[k]).all():
            mcl.predict(motion[k])
        mcl.update(log.scan(k))
        seconds += time.perf_counter() - start
        estimate = mcl.estimate()[0]
        if matcher is not None:
            estimate = refined(matcher, log.scan(k), estimate, log.sensor_pose)
        estimates.append(estimate)
        counts.append(len(mcl.particles))
        if on_step is not None:
            on_step(k, mcl, estimate)
        if progress is not None:
            progress(k + 1, len(log))
    est = np.array(estimates)
    return score_trajectory(est, reference) | {
        "ms_per_update": 1e3 * seconds / len(log),
        "particles_median": float(np.median(counts)),
        "relocalized": mcl.relocalized,
    }, est


def score_trajectory(estimates: np.ndarray, reference: np.ndarray) -> dict[str, Any]:
    """Converged = within 0.2 m and 0.1 rad of the reference and staying there to the end;
    the scan it happened at and the RMSE from there on (None if it never did). Also the first
    scan within those bounds and the share of scans within them from there on (a filter that
    converged early but strays at a few scans where the map disagrees with the reference)."""
    err_t = np.hypot(*(estimates[:, :2] - reference[:, :2]).T)
    err_r = np.abs(wrap_angle(estimates[:, 2] - reference[:, 2]))
    good = (err_t <= 0.2) & (err_r <= 0.1)
    bad = np.flatnonzero(~good)
    at = 0 if bad.size == 0 else int(bad[-1] + 1)
    converged = at < len(estimates)
    after = slice(at, None)
    first = int(np.argmax(good)) if good.any() else None
    return {
        "first_within_at_scan": first,
        "within_after_first": float(good[first:].mean()) if first is not None else None,
        "rmse_after_first_m": (
            float(np.sqrt(np.mean(err_t[first:] ** 2))) if first is not None else None
        ),
        "converged": bool(converged),
        "converged_at_scan": at if converged else None,
        "rmse_m": float(np.sqrt(np.mean(err_t[after] ** 2))) if converged else None,
        "rmse_rad": float(np.sqrt(np.mean(err_r[after] ** 2))) if converged else None,
    }
