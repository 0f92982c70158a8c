"""The beam model of range finders, [PR] Table 6.1 (``beam_range_finder_model``).

A reading z of a beam whose expected range is z* is a mixture of four causes (lecture slides
"Beam-based Proximity Model" and "Resulting Mixture Density")::

    p(z | z*) = z_hit p_hit + z_short p_short + z_max p_max + z_rand p_rand

with p_hit a Gaussian N(z*, sigma^2) truncated to [0, max_range], p_short an exponential of
rate lambda_short truncated to [0, z*], p_max the lecture's narrow uniform of width ``z_small`` at
max_range (``z_small=None``: [PR]'s point mass), p_rand uniform on [0, max_range). Both truncation
normalisers are exact, so the density integrates to 1 over [0, max_range]. Readings at or above
max_range, and +inf (REP-117 no return), are max readings; NaN and negative readings have density
0 (log density -inf). The densities are computed in the Rust core, in log space.

The hit Gaussian's standard deviation follows a range law, sigma = sigma_hit + sigma_hit_slope
z*: on real lasers the error grows with range (the robot's and the beam's angular jitter move
the end point in proportion to z*; measured on the project's four logs, the law's held-out
log-likelihood is 0.01-0.06 nats a beam above one sigma's, docs/transfer.md), and one sigma_hit
is overconfident far away. Deviation from [PR]: eq. 6.4 has one sigma_hit, the slope's default
0.

:class:`BeamParams` holds the parameters and this density; :class:`BeamModel` binds them to a ray
caster, so that it scores whole scans from poses, p(z | x, m) (the contract of
:mod:`sensormodels.models.contract`).

Deviation from [PR]: where z* <= 0 the truncated exponential has no support and its term is 0.

Learning: ``fit_beam_em`` is the expectation-maximisation of [PR] Table 6.2
(``learn_intrinsic_parameters``), run in the Rust core, with two corrections, each a
``Deviation from [PR]``:

- responsibilities include the current weights (e_ik proportional to w_k p_k(z_i)); Table 6.2
  omits them, and without them the weights do not converge to the maximum-likelihood estimate;
- lambda_short's M-step is the exact root (safeguarded Newton) of
  sum_i e_i,short (1/lambda - z_i - z*_i e^(-lambda z*_i) / (1 - e^(-lambda z*_i))) = 0:
  Table 6.2's closed form ignores the truncated exponential's normaliser and is biased (on 1e6
  readings sampled with lambda = 0.5 it converges to 0.70).

sigma_hit's update is the stationary point of the expected log-likelihood of the Gaussian
truncated to [0, max_range] (Table 6.2's closed form ignores the truncation); it is kept only
when it does not lower that likelihood (otherwise the previous sigma stays), so the iteration
never decreases the log-likelihood (generalised EM). ``sigma_law="linear"`` learns the range
law's sigma_hit and slope together, by Fisher scoring on the same expected log-likelihood.
``fit_beam_ml`` maximises the likelihood directly (scipy.optimize, n - 1 free weights and the last
from the normalisation, as the lecture's "Approximation" slide says), as a cross-check.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize, special

from .. import _core, presets
from .._validation import (
    as_float_array,
    as_poses,
    as_vector,
    choice,
    count,
    generator,
    positive,
    real,
)
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from ..grid import OccupancyGrid
from ..memory import memory_limit as budget
from ..raycast import RayCaster
from ..scan import BeamClass, LaserScan
from .contract import Array, Beams, RangeModel

CAUSES = ("hit", "short", "max", "rand")
WEIGHTS = ("z_hit", "z_short", "z_max", "z_rand")

Z_SMALL = presets.Z_SMALL
BEAM_SKIP = ("beam_skip_distance", "beam_skip_threshold", "beam_skip_error_threshold")


def _beam_skip(option: bool | tuple[float, float, float] | None) -> tuple[float, ...] | None:
    if option is None or option is False:
        return None
    if option is True:
        return tuple(float(presets.NAV2[k]) for k in BEAM_SKIP)
    values = tuple(float(v) for v in option)
    if len(values) != 3:
        raise InvalidArgumentError(
            f"beam_skip: {option!r}; expected True or (distance, threshold, error_threshold)"
        )
    return values


@functools.lru_cache(maxsize=8)
def _table(params: BeamParams, delta: float, memory_limit: int) -> _core.BeamTable:
    return _core.BeamTable(params.core, delta, memory_limit)


def _paired(z: npt.ArrayLike, z_exp: npt.ArrayLike) -> tuple[Array, Array, tuple[int, ...]]:
    """Readings and expected ranges broadcast together, flat and contiguous, and their shape."""
    a, b = as_float_array("z", z), as_float_array("z_exp", z_exp)
    try:
        a, b = np.broadcast_arrays(a, b)
    except ValueError:
        raise ShapeError(f"z, z_exp: shapes {a.shape} and {b.shape} do not broadcast") from None
    return np.ascontiguousarray(a.ravel()), np.ascontiguousarray(b.ravel()), a.shape


@dataclass(frozen=True)
class BeamParams:
    """The beam model's parameters, frozen and validated by the core once, with the density
    p(z | z*) they define, after scipy.stats. The same object goes from :meth:`fit` to a
    parameter file (:mod:`sensormodels.io.amcl`) to :class:`BeamModel` in a filter.

    Parameters
    ----------
    z_hit, z_short, z_max, z_rand : float
        Weights of the four causes: >= 0, summing to 1 within 1e-9 (or pass ``normalize=True``).
    sigma_hit : float
        Standard deviation of the hit Gaussian at z* = 0, metres (> 0).
    lambda_short : float
        Rate of the short-reading exponential, 1 / m (> 0).
    max_range : float
        The sensor's maximum range, metres (> 0).
    z_small : float or None
        Width of p_max's narrow uniform below max_range (the lecture's z_small), or None for a
        point mass at max_range. Log-likelihoods under the two differ by log(z_small) per max
        reading: compare scores under one convention only.
    sigma_hit_slope : float
        Growth of the hit Gaussian's standard deviation with the expected range (m per m,
        >= 0): sigma = sigma_hit + sigma_hit_slope z*. Default 0, [PR]'s one sigma_hit.

    References
    ----------
    [PR] Table 6.1, equations 6.4-6.12.
    """

    z_hit: float
    z_short: float
    z_max: float
    z_rand: float
    sigma_hit: float
    lambda_short: float
    max_range: float
    z_small: float | None = Z_SMALL
    sigma_hit_slope: float = 0.0
    normalize: InitVar[bool] = False
    core: Any = field(init=False, repr=False, compare=False, hash=False)
    """The core's validated copy, which every call into the core takes."""

    def __post_init__(self, normalize: bool) -> None:
        weights = [real(n, getattr(self, n)) for n in WEIGHTS]
        if normalize and all(np.isfinite(weights)) and min(weights) >= 0 and sum(weights) > 0:
            weights = [w / sum(weights) for w in weights]
        for name, w in zip(WEIGHTS, weights, strict=True):
            object.__setattr__(self, name, w)
        for name in ("sigma_hit", "lambda_short", "max_range", "sigma_hit_slope"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        if self.z_small is not None:
            object.__setattr__(self, "z_small", real("z_small", self.z_small))
        z_hit, z_short, z_max, z_rand = weights
        core = _core.BeamParams(
            z_hit,
            z_short,
            z_max,
            z_rand,
            self.sigma_hit,
            self.lambda_short,
            self.max_range,
            self.z_small,
            self.sigma_hit_slope,
        )
        object.__setattr__(self, "core", core)

    @classmethod
    def _from_core(cls, core: Any) -> BeamParams:
        """The parameters of a validated core object (what the core's fit returns)."""
        v = core.values()
        return cls(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8])

    def bind(self, grid: OccupancyGrid, *, caster: str = "marching") -> BeamModel:
        """The measurement model of these parameters on ``grid``: z* cast by a ``caster``
        :class:`~sensormodels.RayCaster` of the parameters' max range."""
        return BeamModel(self, RayCaster(grid, caster, max_range=self.max_range))

    def sigma(self, z_exp: npt.ArrayLike) -> Array:
        """The hit Gaussian's standard deviation at expected range ``z_exp`` (clipped to
        [0, max_range]): sigma_hit + sigma_hit_slope z*."""
        e = np.clip(as_float_array("z_exp", z_exp), 0.0, self.max_range)
        out: Array = self.sigma_hit + self.sigma_hit_slope * e
        return out

    @property
    def weights(self) -> Array:
        """(z_hit, z_short, z_max, z_rand)."""
        return np.array([self.z_hit, self.z_short, self.z_max, self.z_rand])

    def logpdf(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> Array:
        """log p(z | z*), broadcasting ``z`` against ``z_exp`` (metres)."""
        a, b, shape = _paired(z, z_exp)
        out: Array = _core.beam_logpdf(self.core, a, b).reshape(shape)
        return out

    def pdf(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> Array:
        """p(z | z*) = exp(logpdf)."""
        return np.exp(self.logpdf(z, z_exp))

    def components(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> dict[str, Array]:
        """Unweighted densities of the four causes, keyed "hit", "short", "max", "rand"."""
        a, b, shape = _paired(z, z_exp)
        logs = _core.beam_log_components(self.core, a, b)
        return {c: np.exp(logs[:, k]).reshape(shape) for k, c in enumerate(CAUSES)}

    def table(self, delta: float | None = None, memory_limit: int | None = None) -> _core.BeamTable:
        """The precomputed log p(z | z*) table of step ``delta`` metres (default sigma_hit / 4),
        cached per model and step. Entries sit on a (z, z*) grid; a reading is shifted to its row
        so that z - z* stays exact and the column is interpolated linearly: the error is at
        most delta^2 / (8 sigma_hit^2) nats from the hit part (0.008 at the default) plus
        lambda_short * delta / 2 from the short part, with p_max's z_small edge off by up to
        delta / 2.
        """
        step = self.sigma_hit / 4 if delta is None else positive("delta", delta)
        return _table(self, step, budget(memory_limit))

    def sample(self, z_exp: npt.ArrayLike, rng: np.random.Generator | int | None = None) -> Array:
        """Readings drawn from the mixture for each expected range (same shape as ``z_exp``)."""
        rng = generator("rng", rng)
        e = np.clip(as_float_array("z_exp", z_exp), 0.0, self.max_range)
        flat = e.ravel()
        cause = rng.choice(4, size=flat.shape, p=self.weights)
        u = rng.uniform(size=flat.shape)
        r, s, lam = self.max_range, self.sigma(flat), self.lambda_short
        # hit: inverse CDF of the Gaussian truncated to [0, max_range]
        lo, hi = special.ndtr(-flat / s), special.ndtr((r - flat) / s)
        hit = np.clip(flat + s * special.ndtri(lo + u * (hi - lo)), 0.0, r)
        # short: inverse CDF of the exponential truncated to [0, z*] (0 where z* = 0)
        short = -np.log1p(u * np.expm1(-lam * flat)) / lam
        maximum = np.full(flat.shape, r) if self.z_small is None else r - self.z_small * u
        rand = r * u
        out = np.choose(cause, [hit, short, maximum, rand])
        return out.reshape(e.shape)

    @classmethod
    def fit(
        cls, z: npt.ArrayLike, z_exp: npt.ArrayLike, max_range: float, **options: Any
    ) -> FitResult[BeamParams]:
        """EM fit to readings and their expected ranges ([PR] Table 6.2); see
        :func:`fit_beam_em` for the options and the corrections to [PR]."""
        return fit_beam_em(z, z_exp, max_range, **options)


def clean_readings(
    z: npt.ArrayLike, z_exp: npt.ArrayLike, max_range: float
) -> tuple[Array, Array, float, int]:
    """The valid readings clipped to ``max_range``, their expected ranges, the max range and
    the number of readings dropped as invalid (NaN, negative)."""
    zz = as_vector("z", z, finite=False)
    ee = as_vector("z_exp", z_exp)
    if zz.shape != ee.shape:
        raise InvalidArgumentError(f"z, z_exp: {zz.size} readings for {ee.size} expected ranges")
    r = positive("max_range", max_range)
    keep = ~np.isnan(zz) & (zz >= 0)
    if not keep.any():
        raise InvalidArgumentError(f"z: no valid readings to fit ({zz.size} NaN or negative)")
    skipped = int(zz.size - keep.sum())
    return np.minimum(zz[keep], r), np.clip(ee[keep], 0.0, r), r, skipped


def _mean_log_likelihood(params: BeamParams, z: Array, z_exp: Array) -> float:
    return float(_core.beam_logpdf(params.core, z, z_exp).mean())


def fit_beam_em(
    z: npt.ArrayLike | Sequence[npt.ArrayLike],
    z_exp: npt.ArrayLike | Sequence[npt.ArrayLike],
    max_range: float | Sequence[float],
    z_small: float | None = Z_SMALL,
    start: BeamParams | None = None,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    accelerate: bool = True,
    log_weights: Sequence[float] | str | None = None,
    sigma_law: str = "constant",
) -> FitResult[BeamParams]:
    """EM fit of the beam model to readings ``z`` with expected ranges ``z_exp`` (1-D, metres).

    Invalid readings (NaN, negative) are dropped; +inf and readings beyond max_range are max
    readings. Converged when the mean log-likelihood per reading improves by less than
    ``tolerance`` from one iteration to the next. With ``accelerate`` (the default) an
    iteration is a SQUAREM cycle (Varadhan & Roland 2008: two EM steps, an extrapolation along
    them, one EM step from there, kept only if it is no worse than the plain steps): the same
    fixed point in a fraction of the steps, and the trace still never decreases.

    Pooled: ``z``, ``z_exp`` and ``max_range`` may be sequences with one entry a log — one fit
    of all their readings, each log at its laser's max range, the other parameters shared
    (the result carries the largest max range). It is the fit :func:`sensormodels.fleet.fit`
    makes on many machines, to the bit. ``log_weights`` weighs each log's readings: one
    number a log, or ``"alike"`` for every log alike however many readings it has (1 / its
    readings); default every reading alike.

    ``sigma_law``: ``"constant"`` learns [PR]'s one sigma_hit (the start's slope must be 0);
    ``"linear"`` learns the range law sigma = sigma_hit + sigma_hit_slope z* (a start without a
    slope starts at :data:`SLOPE_START`). Which law a log's data support is
    :func:`sensormodels.learning.select_beam_model`'s held-out choice.

    References
    ----------
    [PR] Table 6.2 (learn_intrinsic_parameters), with the corrections in the module notes.
    """
    pooled = _is_pooled(z)
    if log_weights is not None and not pooled:
        raise InvalidArgumentError("log_weights: only for a pooled fit (z a sequence of logs)")
    if pooled:
        logs = _pooled_readings(z, z_exp, max_range)  # type: ignore[arg-type]
    else:
        logs = [clean_readings(z, z_exp, max_range)]  # type: ignore[arg-type]
    model = _checked_start(start, max(log[2] for log in logs), z_small, sigma_law)
    options = (int(max_iterations), float(tolerance), bool(accelerate))
    if pooled:
        zs, es, rs = [x[0] for x in logs], [x[1] for x in logs], [x[2] for x in logs]
        weights = _log_weights(log_weights, [x.size for x in zs])
        core, iterations, converged, trace = _core.beam_em_pooled(
            model.core, zs, es, rs, *options, weights
        )
    else:
        core, iterations, converged, trace = _core.beam_em(
            model.core, logs[0][0], logs[0][1], *options
        )
    skipped = sum(log[3] for log in logs)
    return beam_fit_result(BeamParams._from_core(core), converged, iterations, trace, skipped)


#: The laws of the hit Gaussian's standard deviation :func:`fit_beam_em` learns.
SIGMA_LAWS = ("constant", "linear")
#: The range law's start slope where the start has none: 5 mm of sigma a metre of range, the
#: order the project's logs show (4-20 mm / m).
SLOPE_START = 0.005


def _checked_start(
    start: BeamParams | None, max_range: float, z_small: float | None, sigma_law: str
) -> BeamParams:
    """The EM's start (``start``, else :func:`em_start`) for ``sigma_law``, or an error where
    it is not of the fit's max range and max-range convention."""
    model = law_start(
        start or em_start(max_range, z_small), choice("sigma_law", sigma_law, SIGMA_LAWS)
    )
    if model.max_range != max_range or model.z_small != z_small:
        raise InvalidArgumentError(
            f"start: max_range {model.max_range} and z_small {model.z_small} must be the fit's "
            f"{max_range} and {z_small}"
        )
    return model


def law_start(start: BeamParams, law: str) -> BeamParams:
    """The EM's start for ``law``: the core learns the slope of a start that has one."""
    if law == "constant" and start.sigma_hit_slope > 0:
        raise InvalidArgumentError(
            f"start: sigma_hit_slope {start.sigma_hit_slope}; the constant law has none "
            "(pass sigma_law='linear')"
        )
    if law == "linear" and start.sigma_hit_slope == 0:
        return dataclasses.replace(start, sigma_hit_slope=SLOPE_START)
    return start


def em_start(max_range: float, z_small: float | None = Z_SMALL) -> BeamParams:
    """The EM's default start: broad (sigma_hit 0.5 m, lambda_short 1 / m), every cause
    weighted, so that none starts without support."""
    return BeamParams(0.6, 0.1, 0.1, 0.2, 0.5, 1.0, max_range=max_range, z_small=z_small)


def beam_fit_result(
    params: BeamParams, converged: bool, iterations: int, trace: list[float], skipped: int = 0
) -> FitResult[BeamParams]:
    """The outcome of the beam EM, ``lambda_short`` named where it ended on a bound of the
    core's bracket: not an optimum (on the real logs: the short readings spread evenly below
    z*, which the exponential fits best as it flattens)."""
    low, high = _core.BEAM_LAMBDA_RANGE
    at_bounds: tuple[str, ...] = ()
    if not low * 1.001 < params.lambda_short < high / 1.001:
        at_bounds = ("lambda_short",)
    if 0 < params.sigma_hit_slope <= _core.BEAM_SLOPE_FLOOR * 1.001:
        at_bounds += ("sigma_hit_slope",)
    return FitResult(params, converged, iterations, trace, skipped=skipped, at_bounds=at_bounds)


def _log_weights(weights: Sequence[float] | str | None, sizes: list[int]) -> list[float] | None:
    """A pooled fit's weight of each log's readings (None: 1 each)."""
    if weights is None:
        return None
    if isinstance(weights, str):
        choice("log_weights", weights, ("alike",))
        return [1.0 / n for n in sizes]
    out = [real(f"log_weights[{k}]", w) for k, w in enumerate(weights)]
    if len(out) != len(sizes):
        raise InvalidArgumentError(f"log_weights: {len(out)} weights for {len(sizes)} logs")
    return out


def _is_pooled(z: Any) -> bool:
    """Whether ``z`` is a sequence of logs' readings, not one log's."""
    return isinstance(z, (list, tuple)) and len(z) > 0 and np.ndim(z[0]) == 1


def _pooled_readings(
    z: Sequence[npt.ArrayLike], z_exp: Any, max_range: Any
) -> list[tuple[Array, Array, float, int]]:
    """:func:`clean_readings` of each log of a pooled fit (``max_range``: one, or one a log)."""
    ranges = [max_range] * len(z) if np.ndim(max_range) == 0 else list(max_range)
    if not (isinstance(z_exp, (list, tuple)) and len(z_exp) == len(z) == len(ranges)):
        raise InvalidArgumentError(
            f"z, z_exp, max_range: {len(z)} logs' readings; expected as many expected ranges "
            "and max ranges (or one max range)"
        )
    out = []
    for k, (a, b, r) in enumerate(zip(z, z_exp, ranges, strict=True)):
        try:
            out.append(clean_readings(a, b, r))
        except InvalidArgumentError as exc:
            raise InvalidArgumentError(f"log {k}: {exc}") from None
    return out


def fit_beam_ml(
    z: npt.ArrayLike,
    z_exp: npt.ArrayLike,
    max_range: float,
    z_small: float | None = Z_SMALL,
    start: BeamParams | None = None,
    sigma_law: str = "constant",
) -> FitResult[BeamParams]:
    """Direct maximum-likelihood fit (SLSQP): z_hit, z_short, z_max free in [0, 1] with their sum
    at most 1, z_rand = 1 - their sum, log sigma_hit and log lambda_short free, and with
    ``sigma_law="linear"`` log sigma_hit_slope: the EM's cross-check."""
    zz, ee, _, skipped = clean_readings(z, z_exp, max_range)
    first = (
        start
        or fit_beam_em(zz, ee, max_range, z_small, max_iterations=5, sigma_law=sigma_law).params
    )
    linear = sigma_law == "linear"

    def unpack(x: Array) -> BeamParams:
        w = [float(v) for v in np.clip(x[:3], 0.0, 1.0)]
        rest = max(1.0 - sum(w), 0.0)
        sigma, lam = float(np.exp(x[3])), float(np.exp(x[4]))
        slope = float(np.exp(x[5])) if linear else 0.0
        return BeamParams(
            w[0], w[1], w[2], rest, sigma, lam, max_range, z_small, slope, normalize=True
        )

    def objective(x: Array) -> float:
        return -_mean_log_likelihood(unpack(x), zz, ee)

    x0 = np.array(
        [
            first.z_hit,
            first.z_short,
            first.z_max,
            np.log(first.sigma_hit),
            np.log(first.lambda_short),
            *([np.log(first.sigma_hit_slope)] if linear else []),
        ]
    )
    result = optimize.minimize(
        objective,
        x0,
        method="SLSQP",
        bounds=[(0, 1)] * 3 + [(np.log(1e-4), np.log(1e3))] * 2 + [(np.log(1e-9), 0.0)] * linear,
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


def scorable_readings(scan: LaserScan) -> tuple[np.ndarray, Array, dict[str, int]]:
    """The beams the beam model scores (valid and no-return readings, the no-returns as max
    readings: +inf), and the count of the rest."""
    kind = scan.classify()
    use = np.flatnonzero((kind == BeamClass.VALID) | (kind == BeamClass.NO_RETURN))
    ranges = np.where(kind[use] == BeamClass.NO_RETURN, np.inf, scan.ranges[use])
    return use, ranges, {"invalid": len(scan) - use.size}


class BeamModel(RangeModel):
    """[PR] Table 6.1 as a measurement model: :class:`BeamParams` bound to a ray caster, so that
    ``log_likelihood(scan, poses)`` is p(z | x, m) with z* cast from each pose in the same Rust
    call (see :mod:`sensormodels.models.contract` for the shared options).

    Parameters
    ----------
    params : BeamParams
    caster : RayCaster
        Casts z* on the map (its ``max_range`` should be the sensor's).
    density : "exact" or "table"
        ``"table"`` reads log p(z | z*) from :meth:`BeamParams.table` of step ``table_delta``.
    beam_skip : bool or (distance, threshold, error_threshold)
        Drop the beams that fewer than a threshold of the poses explain, as nav2_amcl's
        likelihood_field_prob model does (``True``: nav2's 0.5 m, 0.3, 0.9): it assumes such
        beams hit obstacles missing from the map, and is only meaningful for a cloud of poses.
        Not part of [PR].

    Invalid and too-close readings (REP-117 NaN, -inf, below range_min) are not scored;
    no-return readings are max readings.
    """

    def __init__(
        self,
        params: BeamParams,
        caster: RayCaster,
        *,
        density: str = "exact",
        table_delta: float | None = None,
        beam_skip: bool | tuple[float, float, float] | None = None,
    ) -> None:
        if not isinstance(params, BeamParams):
            raise InvalidArgumentError(f"params: expected BeamParams, got {type(params).__name__}")
        if not isinstance(caster, RayCaster):
            raise InvalidArgumentError(f"caster: expected a RayCaster, got {type(caster).__name__}")
        choice("density", density, ("exact", "table"))
        self.params = params
        self.caster = caster
        self._table = params.table(table_delta) if density == "table" else None
        self._skip = _beam_skip(beam_skip)

    def __repr__(self) -> str:
        return f"BeamModel({self.params!r}, {self.caster!r})"

    def _scorable(self, scan: LaserScan) -> tuple[np.ndarray, Array, dict[str, int]]:
        return scorable_readings(scan)

    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        values, used = _core.beam_scan_log_likelihood(
            self.params.core,
            self.caster._core,
            poses,
            list(sensor_pose),
            beams.angles,
            beams.ranges,
            self._table,
            self._skip,
        )
        return values, int(used)

    def nav2_weights(
        self,
        scan: LaserScan,
        poses: npt.ArrayLike,
        max_beams: int = presets.NAV2["max_beams"],
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> Array:
        """nav2_amcl's beam scoring of one scan from N poses, reproduced for comparison: the
        factor ``p = 1 + sum_k pz_k^3`` that multiplies each particle's weight.

        As ``nav2_amcl::BeamModel::sensorFunction``: every ``(K - 1) // (max_beams - 1)``-th beam;
        ``pz = z_hit exp(-(z - z*)^2 / (2 sigma^2))``, plus ``z_short lambda exp(-lambda z)`` when
        z < z*, plus ``z_max`` when z == range_max, plus ``z_rand / range_max`` when
        z < range_max; readings at or below range_min become range_max first (as its laser
        callback does). The terms are unnormalised and the cube sum has no probabilistic meaning
        (nav2's own comment calls it ad hoc); bind a ``bresenham`` RayCaster with
        ``unknown="occupied"``, ``off_map="hit"`` and ``max_range=scan.range_max`` for parity.
        """
        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        step = max((len(scan) - 1) // (count("max_beams (nav2: at least 2)", max_beams, 2) - 1), 1)
        idx = np.arange(0, len(scan), step)
        r_max = scan.range_max
        z = np.where(scan.ranges[idx] <= scan.range_min, r_max, scan.ranges[idx])
        at = as_poses("poses", poses, finite=False)
        z_star = self.caster.cast(at, scan.angles[idx], sensor_pose)
        p = self.params
        with np.errstate(invalid="ignore", over="ignore"):
            d = z - z_star
            pz = p.z_hit * np.exp(-(d * d) / (2 * p.sigma_hit**2))
            short = p.z_short * p.lambda_short * np.exp(-p.lambda_short * z)
            pz = pz + np.where(d < 0, short, 0.0) + np.where(z == r_max, p.z_max, 0.0)
            pz = pz + np.where(z < r_max, p.z_rand / r_max, 0.0)
        out: Array = 1.0 + np.nansum(pz**3, axis=1)
        out[~np.isfinite(at).all(axis=1)] = np.nan  # no pose, no weight
        return out
