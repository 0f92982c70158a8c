"""Monte Carlo localization ([PR] Table 8.2, ``MCL``): the particle filter itself.

Particles are moved by a motion model ([PR] Tables 5.6, 5.3), weighted by any measurement
model of the contract (:mod:`sensormodels.models.contract`) in log space, and resampled by
low-variance resampling ([PR] Table 4.4) when the effective sample size drops below a fraction
of the particle count (resampling only then, a common refinement of Table 8.2, which resamples
every step). How the filter adapts is in :mod:`.adaptation`, its estimate in :mod:`.estimate`.
Sampling, scoring and resampling run in the Rust core with the GIL released; this class keeps
the particles and the bookkeeping.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import logsumexp

from .. import _core, presets
from .._validation import as_float_array, as_pose, count, generator, positive, real
from ..errors import InvalidArgumentError
from ..geometry import wrap_angle
from ..grid import CellState, OccupancyGrid
from ..models.contract import SensorModel
from .adaptation import AugmentedMCL, KLDSampling, Relocalization, annealing_factor
from .estimate import heaviest_cluster_mean


def low_variance_resample(
    weights: np.ndarray, rng: np.random.Generator | int | None = None, count: int | None = None
) -> np.ndarray:
    """Indices of ``count`` (default: as many as weights) particles drawn by [PR] Table 4.4:
    one random offset r in [0, 1/M), then the particles under r + m / M on the cumulative
    weights. Each particle is drawn M w_i times in expectation, with less variance than M
    independent draws."""
    w = np.ascontiguousarray(weights, dtype=float)
    offset = float(generator("rng", rng).uniform())
    out: np.ndarray = _core.low_variance_resample(w, offset, int(count or w.size))
    return out


class MonteCarloLocalization:
    """A particle filter over robot poses on ``grid``.

    Parameters
    ----------
    grid : the map, where random poses are drawn (global starts, recovery); None for a filter
        whose sensor model is bound to no grid (landmarks): it then starts from a pose.
    sensor_model : any measurement model of the contract (a
        :class:`~sensormodels.LikelihoodFieldModel`, a :class:`~sensormodels.BeamModel`, ...),
        bound to the map already.
    motion_model : an :class:`~sensormodels.OdometryMotionModel` (``predict`` takes odometry
        motions) or a :class:`~sensormodels.VelocityMotionModel` (``predict`` takes controls
        (v, w, dt)): anything with ``propagate(poses, u, rng)``.
    n_particles : int, >= 1.
    sensor_pose : the laser's mounting pose on the robot.
    max_beams, tempering : passed to the sensor model's log_likelihood (AMCL's max_beams).
    resample_threshold : resample when the effective sample size falls below this fraction of
        the particle count.
    rng : a seed or a numpy Generator (SPEC 7), for every draw of the filter.
    kld : a :class:`KLDSampling` to adapt the particle count at each resampling
        (``n_particles`` is then the most), or None for a fixed count.
    min_ess : adaptive annealing (:func:`~.adaptation.annealing_factor`): updates are scaled
        down to keep this fraction of the particles effective, so that a spread-out cloud is not
        collapsed by one scan onto a wrong place (global starts); None for plain updates. The
        factor applied last is ``applied_tempering``.
    recovery : an :class:`~.adaptation.AugmentedMCL` (or its two alphas), or None (nav2's
        default 0, 0) for none.
    relocalize : a :class:`Relocalization` (random particles where the fit stays below what the
        model gives at right poses), or None.
    """

    def __init__(
        self,
        grid: OccupancyGrid | None,
        sensor_model: SensorModel,
        motion_model: Any,
        n_particles: int,
        *,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int | None = presets.NAV2["max_beams"],
        tempering: float = 1.0,
        resample_threshold: float = 0.5,
        rng: np.random.Generator | int | None = None,
        kld: KLDSampling | None = None,
        recovery: AugmentedMCL | tuple[float, float] | None = None,
        min_ess: float | None = None,
        relocalize: Relocalization | None = None,
    ) -> None:
        _check_models(sensor_model, motion_model)
        n_particles = count("n_particles", n_particles)
        max_beams = None if max_beams is None else count("max_beams", max_beams)
        tempering = positive("tempering", tempering)
        resample_threshold = real("resample_threshold", resample_threshold)
        if not 0.0 <= resample_threshold <= 1.0:
            raise InvalidArgumentError(
                f"resample_threshold: {resample_threshold}; expected a fraction in [0, 1]"
            )
        if min_ess is not None and not 0.0 < min_ess < 1.0:
            raise InvalidArgumentError(f"min_ess: {min_ess}; expected a fraction in (0, 1)")
        self.grid, self.sensor_model, self.motion_model = grid, sensor_model, motion_model
        self.n = n_particles
        self.sensor_pose = as_pose("sensor_pose", sensor_pose)
        self.max_beams, self.tempering = max_beams, float(tempering)
        self.resample_threshold, self.kld, self.min_ess = float(resample_threshold), kld, min_ess
        self.recovery = AugmentedMCL(*recovery) if isinstance(recovery, tuple) else recovery
        self.relocalize = relocalize
        self.rng = generator("rng", rng)
        self.fits: list[float] = []
        #: log p(z_1:t) as the filter estimates it: the sum over updates of the log of the
        #: weighted mean likelihood (of the tempered likelihood, where tempering is set).
        self.log_evidence = 0.0
        self.relocalized = self.resampled = 0
        self.applied_tempering = self.tempering
        # (log w_slow, log w_fast) of Table 8.3, None until the first update sets them.
        self.log_w: tuple[float, float] | None = None
        self.particles = np.zeros((self.n, 3))
        self.log_weights = np.full(self.n, -np.log(self.n))
        self._posterior: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def initialize_global(self) -> None:
        """Particles uniform over the free cells (uniform position within a cell, any heading)."""
        self.particles = self.uniform_poses(self.n)
        self.log_weights = np.full(self.n, -np.log(self.n))
        self._posterior = None

    def uniform_poses(self, n: int) -> np.ndarray:
        """``n`` poses uniform over the free cells."""
        if self.grid is None:
            raise InvalidArgumentError("grid: None; random poses need a map to draw them on")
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
        cov = as_float_array("covariance", covariance)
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
        m = as_float_array("motion", motion)
        if m.shape != (3,) or not np.isfinite(m).all():
            what = getattr(self.motion_model, "control", "(dx, dy, dtheta)")
            raise InvalidArgumentError(f"motion: {m}; expected a finite {what}")
        self._posterior = None
        self.particles = self.motion_model.propagate(self.particles, m, self.rng)

    def update(self, scan: Any) -> None:
        """Weight the particles by p(scan | particle, map) and resample if the weights have
        degenerated. A scan with nothing to score (every beam max-range) leaves them as they are."""
        scored = self.sensor_model.counts(scan, max_beams=self.max_beams)["scored"]
        if scored == 0:
            return
        ll = self.sensor_model.log_likelihood(
            scan,
            self.particles,
            sensor_pose=self.sensor_pose,
            max_beams=self.max_beams,
            tempering=self.tempering,
        )
        ll = np.where(np.isfinite(ll), ll, -np.inf)
        if np.all(ll == -np.inf):
            return
        fit = float(ll.max()) / (self.tempering * scored)
        full = self.log_weights + ll
        log_mean = float(logsumexp(full))  # the weighted mean likelihood of the scan, as scored
        if self.recovery is not None:
            # The fit of the scan as scored, before any annealing changes its scale.
            self.log_w = self.recovery.follow(self.log_w, log_mean, len(self.particles))
        self.log_evidence += log_mean - float(logsumexp(self.log_weights))
        factor = (
            1.0 if self.min_ess is None else annealing_factor(self.log_weights, ll, self.min_ess)
        )
        self.applied_tempering = self.tempering * factor
        self.log_weights = self.log_weights + ll * factor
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

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (from the log weights, scaled by their largest)."""
        w = np.exp(self.log_weights - self.log_weights.max())
        out: np.ndarray = w / w.sum()
        return out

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
        share = AugmentedMCL.share(self.log_w)
        if share > 0:
            fresh = self.rng.random(len(idx)) < share
            self.particles[fresh] = self.uniform_poses(int(fresh.sum()))
            if self.recovery is not None and self.recovery.nav2:
                self.log_w = None
        self.log_weights = np.full(len(idx), -np.log(len(idx)))
        self.resampled += 1

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The pose estimate and its (3, 3) covariance: the weighted mean (circular mean of the
        heading) of the heaviest cluster of particles, as AMCL reports it.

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
        return heaviest_cluster_mean(particles, annealed, full)


def _check_models(sensor_model: Any, motion_model: Any) -> None:
    """The filter's models answer the contract (by what they can do, not by their class)."""
    if not isinstance(sensor_model, SensorModel):
        raise InvalidArgumentError(
            f"sensor_model: {type(sensor_model).__name__} has no log_likelihood and counts "
            "(see sensormodels.models.contract)"
        )
    if not callable(getattr(motion_model, "propagate", None)):
        raise InvalidArgumentError(
            f"motion_model: {type(motion_model).__name__} has no propagate(poses, u, rng)"
        )
