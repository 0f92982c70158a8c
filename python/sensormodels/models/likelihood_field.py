"""The likelihood field model of range finders, [PR] Table 6.3
(``likelihood_field_range_finder_model``).

The lecture's "Scan-based Model": instead of following each beam, look only at its end point and
score it by the distance d to the closest obstacle::

    p(z | x, m) = z_hit prob(d, sigma_hit) + z_rand / z_max

with prob the zero-mean Gaussian density and d capped at ``max_distance``; max-range readings
are skipped. "Highly efficient, uses 2D tables only; smooth w.r.t. small changes in robot
position; allows gradient descent, scan matching." The field is precomputed once per grid, in the
Rust core, from the exact distance transform of the occupied cells, as a table of log p.

Choices where [PR] is silent, as options of the model: ``unknown="free"`` scores end points
in unknown cells by the field (unknown is free space), ``"uniform"`` by 1 / z_max (Beluga's
``model_unknown_space``); ``off_map="far"`` scores end points off the map by the field at
``max_distance`` (as nav2_amcl), ``"uniform"`` by 1 / z_max. Like [PR], the field is not a
normalised density of the reading: compare scores under one model, not across models.

The range law, as the beam model's: sigma = sigma_hit + sigma_hit_slope z, z the beam's own
reading (the end point's error grows with range; on the project's four logs the law scores
0.006-0.022 nats an end point above one sigma on held-out scans). Deviation from [PR]: one
sigma_hit there (the slope's default 0). The field then reads each cell's squared distance and
each end point's own row of log p (two reads a beam, in the core); the scan matcher and the
gradient take the constant field only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize, special

from .. import _core, presets
from .._validation import as_pose, as_poses, as_vector, choice, count, positive, real
from ..errors import InvalidArgumentError
from ..fit import FitResult
from ..grid import OccupancyGrid
from ..scan import BeamClass, LaserScan
from .contract import Array, Beams, RangeModel


@dataclass(frozen=True)
class LikelihoodFieldParams:
    """[PR] Table 6.3's parameters, frozen and validated by the core once; the same object
    goes from :meth:`fit` to a parameter file to :class:`LikelihoodFieldModel`.

    Parameters
    ----------
    z_hit, z_rand : float
        Weights of the hit (Gaussian in d) and random parts, >= 0, summing to 1 within 1e-9
        (or pass ``normalize=True``). Max-range readings are skipped, so [PR]'s z_max plays no
        part in the score.
    sigma_hit : float
        Standard deviation of the hit Gaussian, metres (a distance to the nearest obstacle).
    max_range : float
        The sensor's maximum range z_max, metres: readings at or beyond it are skipped, and the
        random part is 1 / max_range.
    max_distance : float
        Distances are capped here, metres (nav2's ``laser_likelihood_max_dist``, default 2).
    sigma_hit_slope : float
        Growth of sigma with the reading (m per m, >= 0): sigma = sigma_hit + slope z.
    """

    z_hit: float
    z_rand: float
    sigma_hit: float
    max_range: float
    max_distance: float = presets.NAV2["laser_likelihood_max_dist"]
    sigma_hit_slope: float = 0.0
    normalize: InitVar[bool] = False
    core: Any = field(init=False, repr=False, compare=False, hash=False)
    """The core's validated copy, which the field is built from."""

    def __post_init__(self, normalize: bool) -> None:
        w = [real("z_hit", self.z_hit), real("z_rand", self.z_rand)]
        if normalize and all(np.isfinite(w)) and min(w) >= 0 and sum(w) > 0:
            w = [v / sum(w) for v in w]
        object.__setattr__(self, "z_hit", w[0])
        object.__setattr__(self, "z_rand", w[1])
        for name in ("sigma_hit", "max_range", "max_distance", "sigma_hit_slope"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        values = (*w, self.sigma_hit, self.max_range, self.max_distance, self.sigma_hit_slope)
        object.__setattr__(self, "core", _core.FieldParams(*values))

    def bind(
        self,
        grid: OccupancyGrid,
        *,
        caster: str | None = None,
        unknown: str = "free",
        off_map: str = "far",
    ) -> LikelihoodFieldModel:
        """The measurement model of these parameters on ``grid``, with its ``unknown`` and
        ``off_map`` options; ``caster`` is accepted so that every laser model binds alike, and
        unused (the field casts no rays)."""
        return LikelihoodFieldModel(grid, self, unknown=unknown, off_map=off_map)

    @classmethod
    def fit(
        cls,
        distances: npt.ArrayLike,
        max_range: float,
        max_distance: float = presets.NAV2["laser_likelihood_max_dist"],
        ranges: npt.ArrayLike | None = None,
        sigma_law: str = "constant",
        **options: Any,
    ) -> FitResult[LikelihoodFieldParams]:
        """Learn z_hit, z_rand and sigma_hit by EM from end-point distances of a real log
        (:func:`sensormodels.learning.end_point_distances`); ``options`` go to
        :func:`fit_likelihood_field_em`, which says what mixture the distances follow.
        ``sigma_law="linear"`` learns the range law too, from each distance's reading
        ``ranges`` (:func:`fit_field_law_em`)."""
        law = choice("sigma_law", sigma_law, ("constant", "linear"))
        floor = float(options.get("min_sigma", 0.0))
        if law == "linear":
            if ranges is None:
                raise InvalidArgumentError("ranges: the range law learns from each reading")
            w, rest, sigma, converged, iterations, trace, slope = fit_field_law_em(
                distances, ranges, max_distance, **options
            )
            fitted = (w, rest, sigma, converged, iterations, trace)
            return field_fit_result(fitted, max_range, max_distance, floor, slope)
        fitted = fit_likelihood_field_em(distances, max_distance, **options)
        return field_fit_result(fitted, max_range, max_distance, floor)


class LikelihoodFieldModel(RangeModel):
    """[PR] Table 6.3 bound to one grid: the field of log p built once, in the Rust core, from
    the exact distance transform; ``log_likelihood(scan, poses)`` sums it over the end points
    (the cell each falls in), with the GIL released.

    Parameters
    ----------
    grid : OccupancyGrid
    params : LikelihoodFieldParams
    unknown, off_map : str
        How end points in unknown cells (``"free"`` or ``"uniform"``) and off the map (``"far"``
        or ``"uniform"``) are scored; see the module notes.

    Max-range, invalid and too-close readings are not scored (REP-117 classes).
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        params: LikelihoodFieldParams,
        *,
        unknown: str = "free",
        off_map: str = "far",
    ) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise InvalidArgumentError(
                f"grid: expected an OccupancyGrid, got {type(grid).__name__}"
            )
        if not isinstance(params, LikelihoodFieldParams):
            raise InvalidArgumentError(
                f"params: expected LikelihoodFieldParams, got {type(params).__name__}"
            )
        self.grid = grid
        self.params = params
        self.unknown = choice("unknown", unknown, ("free", "uniform"))
        self.off_map = choice("off_map", off_map, ("far", "uniform"))
        self._core = _core.LikelihoodField(grid.core, params.core, unknown, off_map)

    def __repr__(self) -> str:
        return f"LikelihoodFieldModel({self.grid!r}, {self.params!r})"

    @property
    def max_range(self) -> float:
        """The sensor's maximum range, metres."""
        return self.params.max_range

    @property
    def field(self) -> npt.NDArray[np.float32]:
        """log p of an end point in each cell, ``(height, width)`` float32, row 0 at the
        bottom (of a reading at z = 0 under the range law)."""
        return self._core.table()[1:-1, 1:-1]

    @property
    def distance(self) -> npt.NDArray[np.float32]:
        """Distance (metres, capped at max_distance) from each cell to the nearest occupied
        cell, ``(height, width)`` float32."""
        return self._core.distance()

    def _scorable(self, scan: LaserScan) -> tuple[np.ndarray, Array, dict[str, int]]:
        kind = scan.classify()
        valid = kind == BeamClass.VALID
        below = valid & (np.nan_to_num(scan.ranges, nan=np.inf) < self.max_range)
        counts = {
            "invalid": int((~valid & (kind != BeamClass.NO_RETURN)).sum()),
            "max_range": int((kind == BeamClass.NO_RETURN).sum() + (valid & ~below).sum()),
        }
        use = np.flatnonzero(below)
        return use, scan.ranges[use], counts

    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        values, scored = self._core.score(poses, list(sensor_pose), beams.angles, beams.ranges)
        return values, int(scored)

    def value_and_gradient(
        self, scan: LaserScan, pose: npt.ArrayLike, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> tuple[float, Array]:
        """The bilinear sum of log p at one robot pose and its gradient with respect to
        (x, y, theta), analytic: the field interpolated between cell centres (one sigma_hit:
        the range law's field has no gradient here)."""
        self.require_constant("value_and_gradient")
        beams = self.beams(scan)
        value, grad = self._core.value_gradient(
            list(as_pose("pose", pose)),
            list(as_pose("sensor_pose", sensor_pose)),
            beams.angles,
            beams.ranges,
        )
        return float(value), np.asarray(grad)

    def require_constant(self, what: str) -> None:
        """An error naming ``what`` where the field is the range law's (its callers read the
        constant field's table)."""
        if self.params.sigma_hit_slope > 0:
            raise InvalidArgumentError(
                f"{what}: the field of one sigma_hit (this one's sigma_hit_slope is "
                f"{self.params.sigma_hit_slope:g})"
            )

    def nav2_weights(
        self,
        scan: LaserScan,
        poses: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int = presets.NAV2["max_beams"],
    ) -> Array:
        """nav2_amcl's likelihood field scoring reproduced, for comparison: the factor
        ``p = 1 + sum pz^3`` (``pz = z_hit exp(-z^2 / 2 sigma^2) + z_rand / max_range``) that
        multiplies a particle's weight, over every ``(K - 1) // (max_beams - 1)``-th beam with
        max-range and NaN readings skipped, end points located by nav2's rounding (a half-cell
        shift), z the capped distance map (``max_distance`` off the map). The cube sum has no
        probabilistic meaning; nav2's own comment calls it ad hoc."""
        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        ranges = np.where(scan.ranges <= scan.range_min, np.inf, scan.ranges)
        p = as_poses("poses", poses, finite=False)
        out: Array = self._core.nav2_weights(
            p,
            list(as_pose("sensor_pose", sensor_pose)),
            np.ascontiguousarray(scan.angles),
            np.ascontiguousarray(ranges),
            count("max_beams (nav2: at least 2)", max_beams, 2),
        )
        out[~np.isfinite(p).all(axis=1)] = np.nan  # no pose, no weight (was finite)
        return out


def field_fit_result(
    fitted: tuple[float, float, float, bool, int, list[float]],
    max_range: float,
    max_distance: float,
    min_sigma: float,
    slope: float = 0.0,
) -> FitResult[LikelihoodFieldParams]:
    """The outcome of the field's EM (:func:`field_em`'s tuple, and the range law's slope),
    sigma_hit named where it ended on its floor ``min_sigma``."""
    z_hit, z_rand, sigma, converged, iterations, trace = fitted
    params = LikelihoodFieldParams(
        z_hit, z_rand, sigma, max_range, max_distance, slope, normalize=True
    )
    at_bounds = ("sigma_hit",) if min_sigma > 0 and sigma <= min_sigma * (1 + 1e-6) else ()
    return FitResult(params, converged, iterations, trace, at_bounds=at_bounds)


def fit_likelihood_field_em(
    d: npt.ArrayLike,
    max_distance: float,
    sigma_start: float = 0.2,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    min_sigma: float = 0.0,
) -> tuple[float, float, float, bool, int, list[float]]:
    """EM fit of [PR] Table 6.3's z_hit, z_rand and sigma_hit to end-point distances ``d``
    (metres, each the distance from a reading's end point to the nearest obstacle, capped at
    ``max_distance``).

    The distances are modelled as a two-part mixture on [0, max_distance]: the hit part a
    half-normal of scale sigma_hit truncated there (the distance of a Gaussian end-point error),
    the random part uniform. Responsibilities include the weights; sigma's M-step maximises the
    expected log-likelihood of the truncated half-normal exactly (bounded scalar search), so
    the log-likelihood never decreases. ``min_sigma`` bounds sigma_hit below: pass half the
    map's cell (distances run between cell centres, so end points that a map matcher has placed
    on the walls give a mass at exactly 0, whose likelihood grows without bound as sigma
    shrinks). Returns (z_hit, z_rand, sigma_hit, converged, iterations, trace of the mean
    log-likelihood per end point).
    """
    dd = as_vector("d", d)
    big = positive("max_distance", max_distance)  # a Python float: big / sigma may be inf
    if dd.size == 0:
        raise InvalidArgumentError("d: no end points to fit")
    if (dd < 0).any():
        raise InvalidArgumentError("d: distances must be >= 0")
    dd = np.ascontiguousarray(np.minimum(dd, big))

    def expectation(w_hit: float, sigma: float) -> list[list[float]]:
        return [_core.field_em_expectation(dd, big, w_hit, sigma)]

    return field_em(expectation, dd.size, big, sigma_start, max_iterations, tolerance, min_sigma)


def fit_field_law_em(
    d: npt.ArrayLike,
    z: npt.ArrayLike,
    max_distance: float,
    sigma_start: float = 0.2,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    min_sigma: float = 0.0,
) -> tuple[float, float, float, bool, int, list[float], float]:
    """:func:`fit_likelihood_field_em` with the range law: the half-normal's scale of distance
    i is sigma_hit + sigma_hit_slope z_i (``z`` the readings the distances belong to). The
    M-step of (sigma_hit, slope) is Fisher scoring on the expected log-likelihood of the
    truncated half-normals, each step halved until it does not decrease (generalised EM: the
    trace never decreases). In NumPy, not the core: every pass touches every end point (about
    0.1 s an iteration a million end points here). Returns :func:`fit_likelihood_field_em`'s
    tuple and the slope."""
    dd, zz = as_vector("d", d), as_vector("z", z)
    if dd.shape != zz.shape:
        raise InvalidArgumentError(f"d, z: {dd.size} distances for {zz.size} readings")
    big = positive("max_distance", max_distance)
    if dd.size == 0 or (dd < 0).any() or (zz < 0).any():
        raise InvalidArgumentError("d, z: expected end-point distances and readings >= 0")
    dd = np.minimum(dd, big)
    w, law, converged = 0.5, (float(sigma_start), 0.005), False
    trace: list[float] = []
    while not converged and len(trace) < max_iterations:
        ll, r = _law_expectation(dd, zz, big, w, law)
        trace.append(ll / dd.size)
        converged = len(trace) > 1 and abs(trace[-1] - trace[-2]) < tolerance
        if not converged:
            w = float(np.clip(r.mean(), 1e-12, 1 - 1e-12))
            law = _law_step(r, dd, zz, big, law, max(min_sigma, 1e-9))
    return w, 1 - w, law[0], converged, len(trace), trace, law[1]


def distance_log_likelihood(
    params: LikelihoodFieldParams, d: npt.ArrayLike, z: npt.ArrayLike | None = None
) -> float:
    """Mean log-likelihood an end point of distances ``d`` (readings ``z``; needed for the
    range law) under the mixture the field's EM fits (:func:`fit_likelihood_field_em`): what a
    held-out comparison of field models scores."""
    dd = np.minimum(as_vector("d", d), params.max_distance)
    zz = np.zeros_like(dd) if z is None else as_vector("z", z)
    if params.sigma_hit_slope > 0 and z is None:
        raise InvalidArgumentError("z: the range law scores each distance at its reading")
    law = (params.sigma_hit, params.sigma_hit_slope)
    return _law_expectation(dd, zz, params.max_distance, params.z_hit, law)[0] / dd.size


def _law_expectation(
    d: Array, z: Array, big: float, w: float, law: tuple[float, float]
) -> tuple[float, Array]:
    """The log-likelihood and the hit responsibilities at weight ``w`` and the law."""
    log_hit = np.log(w) + _law_terms(d, z, big, law)[0]
    log_rand = np.log1p(-w) - np.log(big)
    total = np.logaddexp(log_hit, log_rand)
    return float(total.sum()), np.exp(log_hit - total)


def _law_terms(
    d: Array, z: Array, big: float, law: tuple[float, float]
) -> tuple[Array, Array, Array]:
    """Per distance: log of the truncated half-normal, its derivative in sigma, and sigma."""
    s = law[0] + law[1] * z
    with np.errstate(over="ignore"):  # a huge max_distance: u = inf, the mass 1
        u = big / (s * np.sqrt(2))
    mass = special.erf(u)
    log_p = np.log(2 / (s * np.sqrt(2 * np.pi))) - np.log(mass) - 0.5 * (d / s) ** 2
    # d log(mass) / d sigma = -(2 / sqrt(pi)) e^(-u^2) u / (sigma mass), 0 in f64 beyond u = 27
    near = np.minimum(u, 27.0)
    dmass = np.where(u < 27, -2 / np.sqrt(np.pi) * np.exp(-(near**2)) * near / (s * mass), 0.0)
    return log_p, (d * d) / s**3 - 1 / s - dmass, s


def _law_step(
    r: Array, d: Array, z: Array, big: float, law: tuple[float, float], floor: float
) -> tuple[float, float]:
    """Fisher scoring of sum r log p over (sigma_hit, slope) from ``law``, sigma_hit held at
    least ``floor`` and the slope at least 0."""

    # The terms at the law accepted last serve its Q and the next step's gradient.
    terms = _law_terms(d, z, big, law)
    current = float((r * terms[0]).sum())
    for _ in range(20):
        _, g, s = terms
        f = 2 * r / s**2
        grad = np.array([(r * g).sum(), (r * g * z).sum()])
        fisher = np.array([[f.sum(), (f * z).sum()], [(f * z).sum(), (f * z * z).sum()]])
        step = np.linalg.lstsq(fisher, grad, rcond=None)[0]
        t = 1.0
        while t > 1e-3:
            trial = (max(law[0] + t * step[0], floor, 0.5 * law[0]), max(law[1] + t * step[1], 0.0))
            tried = _law_terms(d, z, big, trial)
            value = float((r * tried[0]).sum())
            if value >= current:
                break
            t *= 0.5
        else:
            return law
        small = abs(trial[0] - law[0]) <= 1e-10 * law[0] and abs(trial[1] - law[1]) <= 1e-12
        law, current, terms = trial, value, tried
        if small:
            break
    return law


def _sigma_step(r_sum: float, rd_sum: float, sigma: float, big: float, min_sigma: float) -> float:
    """The M-step of sigma_hit: the maximum of the truncated half-normal's expected
    log-likelihood (bounded scalar search around the closed form), held at least
    ``min_sigma``, kept only if it does not lower the expected log-likelihood."""

    def q(s: float) -> float:
        mass = 2 * special.ndtr(big / float(s)) - 1
        return -(r_sum * math.log(2 / (s * math.sqrt(2 * math.pi)) / mass) - 0.5 * rd_sum / s**2)

    closed = math.sqrt(rd_sum / max(r_sum, 1e-300))
    bound = (min(closed, sigma) / 4, max(closed, sigma) * 4)
    best = optimize.minimize_scalar(q, bounds=bound, method="bounded", options={"xatol": 1e-10})
    step = max(float(best.x), min_sigma)  # q is unimodal: a floor not binding changes nothing
    return step if q(step) <= q(sigma) else sigma


def field_em(
    expectation: Callable[[float, float], Sequence[Sequence[float]]],
    n: int,
    max_distance: float,
    sigma_start: float = 0.2,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    min_sigma: float = 0.0,
    start: tuple[float, float, list[float], bool] | None = None,
    after: Callable[[float, float, list[float], bool], None] | None = None,
) -> tuple[float, float, float, bool, int, list[float]]:
    """:func:`fit_likelihood_field_em` over ``n`` distances wherever they are:
    ``expectation(w_hit, sigma)`` returns the E-step's sums of each chunk of them (the core's
    ``field_em_expectation``: the log-likelihood, sum e_hit and sum e_hit d^2, each as a
    (hi, lo) pair), added here exactly (``math.fsum``), so the fit is the same however the
    distances are split (:mod:`sensormodels.fleet` sums them on Dask workers). The M-step
    needs nothing else: the truncated half-normal's expected log-likelihood is
    ``R log(2 / (s sqrt(2 pi) mass(s))) - S / (2 s^2)`` with R = sum e_hit, S = sum e_hit d^2.

    ``start`` (w_hit, sigma, trace, converged) goes on from a saved iteration; ``after`` is
    told the same after each (both :mod:`sensormodels.fleet`'s checkpoints)."""
    big = float(max_distance)
    w_hit, sigma, trace, converged = start or (0.5, float(sigma_start), [], False)
    trace = list(trace)
    while not converged and len(trace) < max_iterations:
        chunks = expectation(w_hit, sigma)
        log_likelihood, r_sum, rd_sum = (
            math.fsum(v for c in chunks for v in c[2 * k : 2 * k + 2]) for k in range(3)
        )
        trace.append(log_likelihood / n)
        converged = len(trace) > 1 and abs(trace[-1] - trace[-2]) < tolerance
        if not converged:
            w_hit = float(np.clip(r_sum / n, 1e-12, 1 - 1e-12))
            sigma = _sigma_step(r_sum, rd_sum, sigma, big, min_sigma)
        if after:
            after(w_hit, sigma, trace, converged)
    return w_hit, 1 - w_hit, sigma, converged, len(trace), trace
