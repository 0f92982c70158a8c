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
from .._validation import as_pose, as_poses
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
            object.__setattr__(self, f"alpha{k}", float(getattr(self, f"alpha{k}")))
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
        gen = np.random.default_rng(rng)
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
    ) -> tuple[FitResult[OdometryMotionModel], dict[str, float]]:
        """alpha1 .. alpha4 by maximum likelihood of [PR] Table 5.5: each step's reference poses
        ``before`` -> ``after`` (N, 3) against the odometry's motion (``motions`` (N, 3), the
        odometry's end in the frame of its start; NaN rows are skipped and counted).

        Two departures from [PR] Table 5.5's density, both because the reference poses are not
        exact (a SLAM solution jitters by a few centimetres, also where the robot stands still):

        - a step's rot1 and rot2 are fitted as their sum, the whole turn, whose noise has the
          variance alpha1 (rot1^2 + rot2^2) + 2 alpha2 trans^2 under the model. Where the robot
          turns on the spot the reference's 4 cm of jitter has an arbitrary heading, which makes
          its rot1 anything up to pi (and its rot2 the opposite); the sum is unaffected;
        - each variance (turn, translation) has a constant of the reference's own added, fitted
          jointly and returned beside the fit (``turn_sd_rad``, ``translation_sd_m``): without
          it a residual of 1 cm against a variance of ~0 (a still robot) would decide the fit.

        The alphas are the model's. The variances are linear in all six numbers, so the residuals
        and terms are computed once in the core; L-BFGS-B on their logs with the exact gradient.
        ``at_bounds`` names alphas at the lower end of :data:`VARIANCE_RANGE` (0 in effect)."""
        b, a = as_poses("before", before, finite=False), as_poses("after", after, finite=False)
        m = as_poses("motions", motions, finite=False)
        if not (len(a) == len(b) == len(m)):
            raise InvalidArgumentError(
                f"before, after, motions: {len(b)}, {len(a)}, {len(m)} rows; expected one each"
            )
        ok = np.isfinite(b).all(1) & np.isfinite(a).all(1) & np.isfinite(m).all(1)
        if not ok.any():
            raise InvalidArgumentError("motions: no step with finite poses and odometry to fit")
        table = _core.odometry_residuals(b[ok], a[ok], m[ok])
        errors, terms = table[:, :3], table[:, 3:].reshape(-1, 3, 4)
        # Each step's whole turn (rot1 + rot2, its noise the sum of theirs) and its translation,
        # each with a variance of the reference's own (the last two columns).
        turn = np.arctan2(np.sin(errors[:, 0] + errors[:, 2]), np.cos(errors[:, 0] + errors[:, 2]))
        residual = np.column_stack([turn, errors[:, 1]]).ravel()
        rows = np.stack([terms[:, 0] + terms[:, 2], terms[:, 1]], axis=1).reshape(-1, 4)
        floors = (
            np.tile(np.eye(2), (int(ok.sum()), 1)) if reference_noise else np.zeros((len(rows), 0))
        )
        values, trace, converged, iterations = _fit_variances(residual, np.hstack([rows, floors]))
        alphas = values[:4]
        bounds = tuple(f"alpha{k + 1}" for k, v in enumerate(alphas) if v <= VARIANCE_RANGE[0] * 10)
        fit = FitResult(
            cls(*alphas), converged, iterations, trace, skipped=int((~ok).sum()), at_bounds=bounds
        )
        if not reference_noise:
            return fit, {}
        return fit, {"turn_sd_rad": values[4] ** 0.5, "translation_sd_m": values[5] ** 0.5}


def _fit_variances(
    residual: np.ndarray, terms: np.ndarray
) -> tuple[list[float], list[float], bool, int]:
    """Maximum likelihood of zero-mean Gaussian residuals whose variances are ``terms @ theta``
    (theta >= 0); theta, the mean log-likelihood per residual at each evaluation, whether
    L-BFGS-B converged and its iterations."""
    e2 = residual * residual
    trace: list[float] = []

    def negative(x: np.ndarray) -> tuple[float, np.ndarray]:
        theta = np.exp(x)
        v = terms @ theta
        value = 0.5 * np.sum(np.log(2 * np.pi * v) + e2 / v)
        grad = 0.5 * terms.T @ (1 / v - e2 / (v * v))
        trace.append(-value / len(v))
        return value, grad * theta

    # Start with each variance factor explaining the mean square residual alone.
    x0 = np.log(np.clip(np.mean(e2) / np.maximum(terms.mean(axis=0), 1e-12), 1e-6, 1.0))
    bounds = [tuple(np.log(VARIANCE_RANGE))] * terms.shape[1]
    best = optimize.minimize(negative, x0, jac=True, method="L-BFGS-B", bounds=bounds)
    return [float(v) for v in np.exp(best.x)], trace, bool(best.success), int(best.nit)
