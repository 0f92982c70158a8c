"""The odometry motion model, [PR] Tables 5.5 (``motion_model_odometry``) and 5.6
(``sample_motion_model_odometry``), in the Rust core.

The odometry's motion between two scans is read as a rotation, a translation and a rotation,
each perturbed by zero-mean Gaussian noise whose variance grows with the motion: alpha1 rot^2 +
alpha2 trans^2 for the rotations, alpha3 trans^2 + alpha4 (rot1^2 + rot2^2) for the translation.
A motion is given as the pose of the odometry's end in the frame of its start (what
:meth:`sensormodels.ScanLog.odometry_motion` returns). Two deviations from [PR], as nav2_amcl
makes them: a motion under 1 cm (a turn on the spot, with the odometry's jitter) has no heading
of its own, so all of its turn is rot2; in the variances a rotation counts by its distance to 0
or to pi, so that reversing is not noise of a half turn.

The alphas are learned by maximum likelihood (:meth:`OdometryMotionModel.fit`) from odometry
motions against reference poses: the lecture's "the same learning holds for motion models".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize

from .. import _core, presets
from .._validation import as_pose, as_poses, generator, real
from ..errors import InvalidArgumentError
from ..fit import FitResult

#: Where the fit searches each variance factor (at its lower end an alpha is 0 in effect).
VARIANCE_RANGE = (1e-10, 100.0)


@dataclass(frozen=True)
class OdometryMotionModel:
    """[PR] Table 5.6's noise parameters alpha1 .. alpha4 (nav2_amcl's defaults 0.2 each),
    validated by the core once: the model is its own parameter object (it binds to nothing)."""

    control = "(dx, dy, dtheta)"

    alpha1: float = presets.NAV2["alpha1"]
    alpha2: float = presets.NAV2["alpha2"]
    alpha3: float = presets.NAV2["alpha3"]
    alpha4: float = presets.NAV2["alpha4"]
    core: Any = field(init=False, repr=False, compare=False, hash=False)
    """The core's validated copy of the alphas, which every call into the core takes."""

    def __post_init__(self) -> None:
        for k in range(1, 5):
            object.__setattr__(self, f"alpha{k}", real(f"alpha{k}", getattr(self, f"alpha{k}")))
        object.__setattr__(
            self, "core", _core.OdometryNoise(self.alpha1, self.alpha2, self.alpha3, self.alpha4)
        )

    def document(self) -> dict[str, float]:
        """alpha1 .. alpha4 under nav2's names."""
        return {f"alpha{k}": float(getattr(self, f"alpha{k}")) for k in range(1, 5)}

    def sample(
        self,
        poses: npt.ArrayLike,
        motion: npt.ArrayLike,
        rng: np.random.Generator | int | None = None,
    ) -> np.ndarray:
        """Each pose ``(N, 3)`` moved by ``motion`` with its own noise draw; ``rng`` (a seed or
        a numpy Generator) makes the draw reproducible."""
        gen = generator("rng", rng)
        seed = int(gen.integers(0, 2**63))
        p = as_poses("poses", poses)
        out: np.ndarray = _core.odometry_sample(self.core, p, list(as_pose("motion", motion)), seed)
        return out

    def logpdf(
        self, before: npt.ArrayLike, after: npt.ArrayLike, motion: npt.ArrayLike
    ) -> np.ndarray:
        """log p(after | motion, before) for paired poses ``(N, 3)``."""
        out: np.ndarray = _core.odometry_logpdf(
            self.core,
            as_poses("before", before),
            as_poses("after", after),
            list(as_pose("motion", motion)),
        )
        return out

    def propagate(
        self, poses: npt.ArrayLike, u: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """:meth:`sample` with the motion as the filter's step ``u`` = (dx, dy, dtheta)."""
        return self.sample(poses, u, rng)

    @classmethod
    def fit(
        cls,
        before: npt.ArrayLike,
        after: npt.ArrayLike,
        motions: npt.ArrayLike,
        reference_noise: bool = False,
        outliers: bool = True,
    ) -> tuple[FitResult[OdometryMotionModel], dict[str, float]]:
        """alpha1 .. alpha4 by maximum likelihood of [PR] Table 5.5: each step's reference poses
        ``before`` -> ``after`` (N, 3) against the odometry's motion (``motions`` (N, 3), the
        odometry's end in the frame of its start; NaN rows are skipped and counted).

        Three departures from [PR] Table 5.5's density, because the reference poses are not
        exact (a SLAM solution jitters by a few centimetres and now and then jumps) and odometry
        now and then slips:

        - a step's rot1 and rot2 are fitted as their sum, the whole turn, whose noise has the
          variance alpha1 (rot1^2 + rot2^2) + 2 alpha2 trans^2 under the model. Where the robot
          turns on the spot the reference's 4 cm of jitter has an arbitrary heading, which makes
          its rot1 anything up to pi (and its rot2 the opposite); the sum is unaffected;
        - with ``outliers`` (the default) a step is, with a learned probability, an outlier
          whose turn and translation errors are uniform (over a full turn, and over the range
          of the translation errors seen): the beam model's z_rand for motions. The alphas are
          those of the Gaussian part, which is what a filter draws from. The corrected Intel
          log has none (its share ends at 1e-8, the alphas those of the plain fit); on the
          poses ``tune`` tracks, they are the steps where the matcher found a wrong place, and
          5 % of simulated glitch steps pull the plain fit's alpha1 and alpha2 2.7x and 24x;
        - with ``reference_noise`` each variance (turn, translation) has a constant of the
          reference's own added, fitted jointly and returned beside the fit (``turn_sd_rad``,
          ``translation_sd_m``): without it a residual of 1 cm against a variance of ~0 (a
          still robot) would decide the fit.

        The variances are linear in the alphas (and constants), so the residuals and terms are
        computed once in the core; EM over the outlier share, each M-step L-BFGS-B on the logs
        of the variance factors with the exact gradient. The second value holds
        ``outlier_share`` (and the reference's noise). ``at_bounds`` names alphas at the lower
        end of :data:`VARIANCE_RANGE` (0 in effect)."""
        b, a = as_poses("before", before, finite=False), as_poses("after", after, finite=False)
        m = as_poses("motions", motions, finite=False)
        if not (len(a) == len(b) == len(m)):
            raise InvalidArgumentError(
                f"before, after, motions: {len(b)}, {len(a)}, {len(m)} rows; expected one each"
            )
        ok = np.isfinite(b).all(1) & np.isfinite(a).all(1) & np.isfinite(m).all(1)
        if not ok.any():
            raise InvalidArgumentError("motions: no step with finite poses and odometry to fit")
        residual, rows = _turn_and_translation(b[ok], a[ok], m[ok], reference_noise)
        values, share, trace, converged, iterations = _fit_mixture(residual, rows, outliers)
        alphas = values[:4]
        bounds = tuple(f"alpha{k + 1}" for k, v in enumerate(alphas) if v <= VARIANCE_RANGE[0] * 10)
        fit = FitResult(
            cls(*alphas), converged, iterations, trace, skipped=int((~ok).sum()), at_bounds=bounds
        )
        extra = {"outlier_share": share}
        if reference_noise:
            extra |= {"turn_sd_rad": values[4] ** 0.5, "translation_sd_m": values[5] ** 0.5}
        return fit, extra


def _turn_and_translation(
    before: np.ndarray, after: np.ndarray, motions: np.ndarray, reference_noise: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Each step's whole turn error (rot1 + rot2, its variance terms the sum of theirs) and its
    translation error (N, 2), with their variance terms (N, 2, 4), and with
    ``reference_noise`` a constant of the reference's own for each (N, 2, 6)."""
    table = _core.odometry_residuals(before, after, motions)
    errors, terms = table[:, :3], table[:, 3:].reshape(-1, 3, 4)
    turn = np.arctan2(np.sin(errors[:, 0] + errors[:, 2]), np.cos(errors[:, 0] + errors[:, 2]))
    residual = np.column_stack([turn, errors[:, 1]])
    rows = np.stack([terms[:, 0] + terms[:, 2], terms[:, 1]], axis=1)
    if reference_noise:
        rows = np.concatenate([rows, np.broadcast_to(np.eye(2), (len(rows), 2, 2))], axis=2)
    return residual, rows


#: EM's limits for the outlier share: its start, its largest value, the iterations and the
#: change of any step's responsibility that ends it.
OUTLIER_EM = {"start": 0.05, "largest": 0.5, "iterations": 200, "tolerance": 1e-6}


def _fit_mixture(
    residual: np.ndarray, terms: np.ndarray, outliers: bool
) -> tuple[list[float], float, list[float], bool, int]:
    """Maximum likelihood of steps whose two residuals (N, 2) are zero-mean Gaussians with the
    variances ``terms @ theta`` (terms (N, 2, K), theta >= 0), or, with ``outliers``, both
    uniform with a learned probability. Returns theta, the outlier share, the mean
    log-likelihood per step after each EM iteration, whether it converged and its iterations."""
    # The outliers' density: a full turn, and the span of the translation errors (1 cm at least).
    log_uniform = -np.log(2 * np.pi) - np.log(max(np.ptp(residual[:, 1]), 0.01))
    inlier = np.ones(len(residual))
    share = OUTLIER_EM["start"] if outliers else 0.0
    x0 = np.log(np.clip(np.mean(residual**2) / np.maximum(terms.mean(axis=(0, 1)), 1e-12), 1e-6, 1))
    trace: list[float] = []
    for iteration in range(1, int(OUTLIER_EM["iterations"]) + 1):
        x0, converged = _weighted_variances(residual, terms, inlier, x0)
        v = terms @ np.exp(x0)
        gauss = -0.5 * np.sum(np.log(2 * np.pi * v) + residual**2 / v, axis=1)
        if not outliers:
            trace.append(float(gauss.mean()))
            return [float(t) for t in np.exp(x0)], 0.0, trace, converged, iteration
        a, b = np.log1p(-share) + gauss, np.log(share) + log_uniform
        total = np.logaddexp(a, b)
        trace.append(float(total.mean()))
        updated = np.exp(a - total)
        share = float(np.clip(1 - updated.mean(), 1e-9, OUTLIER_EM["largest"]))
        change, inlier = np.abs(updated - inlier).max(), updated
        if change < OUTLIER_EM["tolerance"]:
            break
    done = converged and change < OUTLIER_EM["tolerance"]
    return [float(t) for t in np.exp(x0)], share, trace, done, iteration


def _weighted_variances(
    residual: np.ndarray, terms: np.ndarray, weight: np.ndarray, x0: np.ndarray
) -> tuple[np.ndarray, bool]:
    """The logs of theta maximizing the ``weight``-ed Gaussian log-likelihood of the residuals
    (N, 2) with variances ``terms @ theta``, from ``x0``; and whether L-BFGS-B converged."""
    e2 = residual * residual

    def negative(x: np.ndarray) -> tuple[float, np.ndarray]:
        theta = np.exp(x)
        v = terms @ theta
        value = 0.5 * np.sum(weight[:, None] * (np.log(2 * np.pi * v) + e2 / v))
        grad = 0.5 * np.einsum("n,nc,nck->k", weight, 1 / v - e2 / (v * v), terms)
        return value, grad * theta

    bounds = [tuple(np.log(VARIANCE_RANGE))] * terms.shape[2]
    best = optimize.minimize(negative, x0, jac=True, method="L-BFGS-B", bounds=bounds)
    return best.x, bool(best.success)
