"""Learning the beam model's parameters from readings and their expected ranges.

``fit_beam_em`` is the expectation-maximisation of [PR] Table 6.2 (``learn_intrinsic_parameters``),
run in the Rust core, with two corrections, each a ``Deviation from [PR]``:

- responsibilities include the current weights (e_ik proportional to w_k p_k(z_i)); Table 6.2
  omits them, and without them the weights do not converge to the maximum-likelihood estimate;
- lambda_short's M-step is the exact root (safeguarded Newton) of
  sum_i e_i,short (1/lambda - z_i - z*_i e^(-lambda z*_i) / (1 - e^(-lambda z*_i))) = 0:
  Table 6.2's closed form ignores the truncated exponential's normaliser and is biased (on 1e6
  readings sampled with lambda = 0.5 it converges to 0.70).

sigma_hit's update is Table 6.2's closed form, which ignores the Gaussian's truncation to
[0, max_range]; it is kept only when it does not lower the expected log-likelihood (otherwise the
previous sigma stays), so the iteration never decreases the log-likelihood (generalised EM).
``fit_beam_ml`` maximises the likelihood directly (scipy.optimize, n - 1 free weights and the last
from the normalisation, as the lecture's "Approximation" slide says), as a cross-check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize, special

from . import _core
from ._validation import as_vector, positive
from .errors import InvalidArgumentError
from .models.beam import BeamModel


@dataclass(frozen=True)
class FitResult:
    """The outcome of a fit, after ``scipy.stats.fit``."""

    model: Any
    """The fitted model (a BeamModel, or a LikelihoodFieldModel)."""
    converged: bool
    iterations: int
    log_likelihood_trace: list[float] = field(default_factory=list)
    """Mean log-likelihood per reading after each iteration."""
    skipped: int = 0
    """Readings left out as invalid (NaN, negative)."""

    @property
    def log_likelihood_per_beam(self) -> float:
        """Mean log-likelihood per reading of the final model."""
        return self.log_likelihood_trace[-1] if self.log_likelihood_trace else float("nan")

    def plot(self, ax: Any = None) -> Any:
        """The log-likelihood trace (matplotlib axes)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3))
        ax.plot(np.arange(len(self.log_likelihood_trace)), self.log_likelihood_trace, "o-", ms=3)
        ax.set_xlabel("iteration (0 = start)")
        ax.set_ylabel("log-likelihood per beam")
        return ax


def _model(
    weights: npt.ArrayLike, sigma: float, lam: float, max_range: float, z_small: float | None
) -> BeamModel:
    """A model from four weights (normalised) and the other parameters."""
    w = [float(v) for v in np.asarray(weights)]
    return BeamModel(
        w[0],
        w[1],
        w[2],
        w[3],
        sigma_hit=sigma,
        lambda_short=lam,
        max_range=max_range,
        z_small=z_small,
        normalize=True,
    )


def _inputs(
    z: npt.ArrayLike, z_exp: npt.ArrayLike, max_range: float
) -> tuple[np.ndarray, np.ndarray, int]:
    zz = as_vector("z", z, finite=False)
    ee = as_vector("z_exp", z_exp)
    if zz.shape != ee.shape:
        raise InvalidArgumentError(f"z, z_exp: {zz.size} readings for {ee.size} expected ranges")
    positive("max_range", max_range)
    keep = ~np.isnan(zz) & (zz >= 0)
    if not keep.any():
        raise InvalidArgumentError(f"z: no valid readings to fit ({zz.size} NaN or negative)")
    skipped = int(zz.size - keep.sum())
    return np.minimum(zz[keep], max_range), np.clip(ee[keep], 0.0, max_range), skipped


def _mean_log_likelihood(model: BeamModel, z: np.ndarray, z_exp: np.ndarray) -> float:
    return float(_core.beam_logpdf(z, z_exp, model._params(), model.z_small).mean())


def fit_beam_em(
    z: npt.ArrayLike,
    z_exp: npt.ArrayLike,
    max_range: float,
    z_small: float | None = 0.05,
    start: BeamModel | None = None,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    accelerate: bool = True,
) -> FitResult:
    """EM fit of the beam model to readings ``z`` with expected ranges ``z_exp`` (1-D, metres).

    Invalid readings (NaN, negative) are dropped; +inf and readings beyond max_range are max
    readings. Converged when the mean log-likelihood per reading improves by less than
    ``tolerance`` from one iteration to the next. With ``accelerate`` (the default) an
    iteration is a SQUAREM cycle (Varadhan & Roland 2008: two EM steps, an extrapolation along
    them, one EM step from there, kept only if it is no worse than the plain steps): the same
    fixed point in a fraction of the steps, and the trace still never decreases.

    References
    ----------
    [PR] Table 6.2 (learn_intrinsic_parameters), with the corrections in the module docs.
    """
    zz, ee, skipped = _inputs(z, z_exp, max_range)
    model = start or BeamModel(
        0.6, 0.1, 0.1, 0.2, sigma_hit=0.5, lambda_short=1.0, max_range=max_range, z_small=z_small
    )
    if model.max_range != max_range or model.z_small != z_small:
        raise InvalidArgumentError(
            f"start: max_range {model.max_range} and z_small {model.z_small} must be the fit's "
            f"{max_range} and {z_small}"
        )
    params, iterations, converged, trace = _core.beam_em(
        zz, ee, model._params(), z_small, int(max_iterations), float(tolerance), bool(accelerate)
    )
    fitted = _model(params[:4], params[4], params[5], max_range, z_small)
    return FitResult(fitted, converged, iterations, trace, skipped=skipped)


def fit_beam_ml(
    z: npt.ArrayLike,
    z_exp: npt.ArrayLike,
    max_range: float,
    z_small: float | None = 0.05,
    start: BeamModel | None = None,
) -> FitResult:
    """Direct maximum-likelihood fit (SLSQP): z_hit, z_short, z_max free in [0, 1] with their sum
    at most 1, z_rand = 1 - their sum, log sigma_hit and log lambda_short free."""
    zz, ee, skipped = _inputs(z, z_exp, max_range)
    first = start or fit_beam_em(zz, ee, max_range, z_small, max_iterations=5).model

    def unpack(x: np.ndarray) -> BeamModel:
        w = np.clip(x[:3], 0.0, 1.0)
        rest = max(1.0 - w.sum(), 0.0)
        return _model([*w, rest], float(np.exp(x[3])), float(np.exp(x[4])), max_range, z_small)

    def objective(x: np.ndarray) -> float:
        return -_mean_log_likelihood(unpack(x), zz, ee)

    x0 = np.array(
        [
            first.z_hit,
            first.z_short,
            first.z_max,
            np.log(first.sigma_hit),
            np.log(first.lambda_short),
        ]
    )
    result = optimize.minimize(
        objective,
        x0,
        method="SLSQP",
        bounds=[(0, 1)] * 3 + [(np.log(1e-4), np.log(1e3))] * 2,
        constraints=[{"type": "ineq", "fun": lambda x: 1.0 - x[:3].sum()}],
        options={"ftol": 1e-12, "maxiter": 500},
    )
    model = unpack(result.x)
    return FitResult(
        model,
        bool(result.success),
        int(result.nit),
        [-float(result.fun)],
        skipped=skipped,
    )


def fit_likelihood_field_em(
    d: npt.ArrayLike,
    max_distance: float,
    sigma_start: float = 0.2,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
) -> tuple[float, float, float, bool, int, list[float]]:
    """EM fit of [PR] Table 6.3's z_hit, z_rand and sigma_hit to end-point distances ``d``
    (metres, each the distance from a reading's end point to the nearest obstacle, capped at
    ``max_distance``).

    The distances are modelled as a two-part mixture on [0, max_distance]: the hit part a
    half-normal of scale sigma_hit truncated there (the distance of a Gaussian end-point error),
    the random part uniform. Responsibilities include the weights; sigma's M-step maximises the
    expected log-likelihood of the truncated half-normal exactly (bounded scalar search), so
    the log-likelihood never decreases. Returns (z_hit, z_rand, sigma_hit, converged,
    iterations, trace of the mean log-likelihood per end point).
    """
    dd = as_vector("d", d)
    positive("max_distance", max_distance)
    if dd.size == 0:
        raise InvalidArgumentError("d: no end points to fit")
    if (dd < 0).any():
        raise InvalidArgumentError("d: distances must be >= 0")
    dd = np.minimum(dd, max_distance)
    big = max_distance

    def log_half_normal(sigma: float) -> np.ndarray:
        mass = 2 * special.ndtr(big / sigma) - 1
        return np.log(2 / (sigma * np.sqrt(2 * np.pi)) / mass) - 0.5 * (dd / sigma) ** 2

    w_hit, sigma = 0.5, float(sigma_start)
    log_rand = -np.log(big)
    trace: list[float] = []
    converged = False
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (the count is reported)
        hit = np.log(w_hit) + log_half_normal(sigma)
        rand = np.log1p(-w_hit) + log_rand if w_hit < 1 else np.full(dd.shape, -np.inf)
        total = np.logaddexp(hit, rand)
        trace.append(float(total.mean()))
        if len(trace) > 1 and abs(trace[-1] - trace[-2]) < tolerance:
            converged = True
            break
        r = np.exp(hit - total)
        w_hit = float(np.clip(r.mean(), 1e-12, 1 - 1e-12))

        def q(s: float, r: np.ndarray = r) -> float:
            return -float((r * log_half_normal(s)).sum())

        closed = float(np.sqrt((r * dd * dd).sum() / max(r.sum(), 1e-300)))
        bound = (min(closed, sigma) / 4, max(closed, sigma) * 4)
        best = optimize.minimize_scalar(q, bounds=bound, method="bounded", options={"xatol": 1e-10})
        if q(float(best.x)) <= q(sigma):
            sigma = float(best.x)
    return w_hit, 1 - w_hit, sigma, converged, iterations, trace
