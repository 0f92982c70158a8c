"""The beam model of range finders, [PR] Table 6.1 (``beam_range_finder_model``).

A reading z of a beam whose expected range is z* is a mixture of four causes (lecture slides
"Beam-based Proximity Model" and "Resulting Mixture Density")::

    p(z | z*) = z_hit p_hit + z_short p_short + z_max p_max + z_rand p_rand

with p_hit a Gaussian N(z*, sigma_hit^2) truncated to [0, max_range], p_short an exponential of
rate lambda_short truncated to [0, z*], p_max the lecture's narrow uniform of width ``z_small`` at
max_range (``z_small=None``: [PR]'s point mass), p_rand uniform on [0, max_range). Both truncation
normalisers are exact, so the density integrates to 1 over [0, max_range]. Readings at or above
max_range, and +inf (REP-117 no return), are max readings; NaN and negative readings have density
0 (log density -inf). The densities are computed in the Rust core, in log space.

Deviation from [PR]: where z* <= 0 the truncated exponential has no support and its term is 0.
"""

from __future__ import annotations

import functools
from dataclasses import InitVar, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import special

from .. import _core
from .._validation import as_float_array, as_pose, as_poses
from ..errors import InvalidArgumentError

CAUSES = ("hit", "short", "max", "rand")

#: nav2_amcl's defaults of beam_skip_distance, beam_skip_threshold, beam_skip_error_threshold.
NAV2_BEAM_SKIP = (0.5, 0.3, 0.9)


def _beam_skip(option: bool | tuple[float, float, float] | None) -> tuple[float, ...] | None:
    if option is None or option is False:
        return None
    if option is True:
        return NAV2_BEAM_SKIP
    values = tuple(float(v) for v in option)
    if len(values) != 3:
        raise InvalidArgumentError(
            f"beam_skip: {option!r}; expected True or (distance, threshold, error_threshold)"
        )
    return values


@functools.lru_cache(maxsize=8)
def _table(model: BeamModel, delta: float, memory_limit: int) -> Any:
    return _core.BeamTable(model._params(), model.z_small, delta, memory_limit)


def _paired(
    z: npt.ArrayLike, z_exp: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Readings and expected ranges broadcast together, flat and contiguous, and their shape."""
    a, b = np.broadcast_arrays(as_float_array("z", z), as_float_array("z_exp", z_exp))
    return np.ascontiguousarray(a.ravel()), np.ascontiguousarray(b.ravel()), a.shape


@dataclass(frozen=True)
class BeamModel:
    """Frozen beam-model parameters with their densities, after scipy.stats.

    Parameters
    ----------
    z_hit, z_short, z_max, z_rand : float
        Weights of the four causes: >= 0, summing to 1 within 1e-9 (or pass ``normalize=True``).
    sigma_hit : float
        Standard deviation of the hit Gaussian, metres (> 0).
    lambda_short : float
        Rate of the short-reading exponential, 1 / m (> 0).
    max_range : float
        The sensor's maximum range, metres (> 0).
    z_small : float or None
        Width of p_max's narrow uniform below max_range (the lecture's z_small), or None for a
        point mass at max_range. Log-likelihoods under the two differ by log(z_small) per max
        reading: compare scores under one convention only.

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
    z_small: float | None = 0.05
    normalize: InitVar[bool] = False

    def __post_init__(self, normalize: bool) -> None:
        weights = [float(getattr(self, n)) for n in ("z_hit", "z_short", "z_max", "z_rand")]
        if normalize and all(np.isfinite(weights)) and min(weights) >= 0 and sum(weights) > 0:
            weights = [w / sum(weights) for w in weights]
        for name, w in zip(("z_hit", "z_short", "z_max", "z_rand"), weights, strict=True):
            object.__setattr__(self, name, w)
        for name in ("sigma_hit", "lambda_short", "max_range"):
            object.__setattr__(self, name, float(getattr(self, name)))
        # Validation lives in the core (one place, messages naming the parameter).
        _core.beam_logpdf(np.zeros(1), np.ones(1), self._params(), self.z_small)

    def _params(self) -> list[float]:
        return [
            self.z_hit,
            self.z_short,
            self.z_max,
            self.z_rand,
            self.sigma_hit,
            self.lambda_short,
            self.max_range,
        ]

    @property
    def weights(self) -> np.ndarray:
        """(z_hit, z_short, z_max, z_rand)."""
        return np.array([self.z_hit, self.z_short, self.z_max, self.z_rand])

    def logpdf(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> np.ndarray:
        """log p(z | z*), broadcasting ``z`` against ``z_exp`` (metres)."""
        a, b, shape = _paired(z, z_exp)
        return _core.beam_logpdf(a, b, self._params(), self.z_small).reshape(shape)

    def pdf(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> np.ndarray:
        """p(z | z*) = exp(logpdf)."""
        return np.exp(self.logpdf(z, z_exp))

    def components(self, z: npt.ArrayLike, z_exp: npt.ArrayLike) -> dict[str, np.ndarray]:
        """Unweighted densities of the four causes, keyed "hit", "short", "max", "rand"."""
        a, b, shape = _paired(z, z_exp)
        logs = _core.beam_log_components(a, b, self._params(), self.z_small)
        return {c: np.exp(logs[:, k]).reshape(shape) for k, c in enumerate(CAUSES)}

    def log_likelihood(
        self,
        scan: Any,
        poses: npt.ArrayLike,
        caster: Any,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        tempering: float = 1.0,
        max_beams: int | None = None,
        density: str = "exact",
        table_delta: float | None = None,
        beam_skip: bool | tuple[float, float, float] | None = None,
        return_counts: bool = False,
    ) -> Any:
        """log p(z | x, m) of one scan from each of N poses ``(N, 3)``: the sum over beams of
        :meth:`logpdf`, with z* ray cast by ``caster`` (a :class:`~sensormodels.RayCaster`) in the
        same Rust call. Returns ``(N,)``, and with ``return_counts`` also a dict of how many
        beams were scored, skipped as invalid, left out by ``max_beams`` and by ``beam_skip``.

        Invalid and too-close readings (REP-117 NaN, -inf, below range_min) are not scored;
        no-return readings are max readings. ``density="table"`` reads log p(z | z*) from a
        precomputed table of step ``table_delta`` (default sigma_hit / 4; see :meth:`table`).

        Options against the overconfidence of the independence assumption ("Summary Beam-based
        Model": "Overconfident!"), none of them part of [PR]: ``max_beams`` keeps that many beams
        evenly spread over the scan (AMCL's ``max_beams``); ``tempering`` multiplies the
        log-likelihood (p^t: as if the beams carried that fraction of independent evidence);
        ``beam_skip`` drops the beams that fewer than a threshold of the poses explain, as
        nav2_amcl's likelihood_field_prob model does (``True`` = nav2's defaults distance 0.5 m,
        threshold 0.3, error threshold 0.9, or a tuple of the three): it assumes such beams hit
        obstacles missing from the map, and is only meaningful for a cloud of poses.
        """
        from ..raycast import RayCaster
        from ..scan import BeamClass, LaserScan, spread

        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        if not isinstance(caster, RayCaster):
            raise InvalidArgumentError(f"caster: expected a RayCaster, got {type(caster).__name__}")
        if density not in ("exact", "table"):
            raise InvalidArgumentError(f"density: {density!r}; expected 'exact' or 'table'")
        kind = scan.classify()
        use = np.flatnonzero((kind == BeamClass.VALID) | (kind == BeamClass.NO_RETURN))
        counts = {"invalid": len(scan) - use.size, "max_beams": 0, "beam_skip": 0}
        use, counts["max_beams"] = spread(use, max_beams)
        ranges = np.where(kind[use] == BeamClass.NO_RETURN, np.inf, scan.ranges[use])
        p = as_poses("poses", poses, finite=False)
        mount = as_pose("sensor_pose", sensor_pose)
        table = self.table(table_delta) if density == "table" else None
        values, used = _core.beam_scan_log_likelihood(
            caster._core,
            p,
            list(mount),
            np.ascontiguousarray(scan.angles[use]),
            np.ascontiguousarray(ranges),
            self._params(),
            self.z_small,
            float(tempering),
            table,
            _beam_skip(beam_skip),
        )
        counts["beam_skip"] = use.size - used
        counts["scored"] = used
        return (values, counts) if return_counts else values

    def table(self, delta: float | None = None, memory_limit: int = 1 << 30) -> Any:
        """The precomputed log p(z | z*) table of step ``delta`` metres (default sigma_hit / 4),
        cached per model and step. Entries sit on a (z, z*) grid; a reading is shifted to its row
        so that z - z* stays exact and the column is interpolated linearly: the error is at
        most delta^2 / (8 sigma_hit^2) nats from the hit part (0.008 at the default) plus
        lambda_short * delta / 2 from the short part, with p_max's z_small edge off by up to
        delta / 2.
        """
        step = self.sigma_hit / 4 if delta is None else float(delta)
        return _table(self, step, int(memory_limit))

    def nav2_weights(
        self,
        scan: Any,
        poses: npt.ArrayLike,
        caster: Any,
        max_beams: int = 60,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> np.ndarray:
        """nav2_amcl's beam scoring of one scan from N poses, reproduced for comparison: the
        factor ``p = 1 + sum_k pz_k^3`` that multiplies each particle's weight.

        As ``nav2_amcl::BeamModel::sensorFunction``: every ``(K - 1) // (max_beams - 1)``-th beam;
        ``pz = z_hit exp(-(z - z*)^2 / (2 sigma^2))``, plus ``z_short lambda exp(-lambda z)`` when
        z < z*, plus ``z_max`` when z == range_max, plus ``z_rand / range_max`` when
        z < range_max; readings at or below range_min become range_max first (as its laser
        callback does). The terms are unnormalised and the cube sum has no probabilistic meaning
        (nav2's own comment calls it ad hoc); use ``caster`` = a ``bresenham`` RayCaster with
        ``unknown="occupied"``, ``off_map="hit"`` and ``max_range=scan.range_max`` for parity.
        """
        from ..raycast import RayCaster
        from ..scan import LaserScan

        if not isinstance(scan, LaserScan) or not isinstance(caster, RayCaster):
            raise InvalidArgumentError("scan, caster: expected a LaserScan and a RayCaster")
        if int(max_beams) < 2:
            raise InvalidArgumentError(f"max_beams: {max_beams}; nav2 needs at least 2")
        step = max((len(scan) - 1) // (int(max_beams) - 1), 1)
        idx = np.arange(0, len(scan), step)
        r_max = scan.range_max
        z = np.where(scan.ranges[idx] <= scan.range_min, r_max, scan.ranges[idx])
        z_star = caster.cast(poses, scan.angles[idx], sensor_pose)
        with np.errstate(invalid="ignore", over="ignore"):
            d = z - z_star
            pz = self.z_hit * np.exp(-(d * d) / (2 * self.sigma_hit**2))
            pz = pz + np.where(
                d < 0, self.z_short * self.lambda_short * np.exp(-self.lambda_short * z), 0.0
            )
            pz = (
                pz
                + np.where(z == r_max, self.z_max, 0.0)
                + np.where(z < r_max, self.z_rand / r_max, 0.0)
            )
        return 1.0 + np.nansum(pz**3, axis=1)

    @classmethod
    def fit(cls, z: npt.ArrayLike, z_exp: npt.ArrayLike, max_range: float, **options: Any) -> Any:
        """EM fit to readings and their expected ranges ([PR] Table 6.2); returns a FitResult.

        See :func:`sensormodels.fit.fit_beam_em` for the options and the corrections to [PR].
        """
        from ..fit import fit_beam_em

        return fit_beam_em(z, z_exp, max_range, **options)

    def sample(
        self, z_exp: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """Readings drawn from the mixture for each expected range (same shape as ``z_exp``)."""
        rng = np.random.default_rng(rng)
        e = np.clip(as_float_array("z_exp", z_exp), 0.0, self.max_range)
        flat = e.ravel()
        cause = rng.choice(4, size=flat.shape, p=self.weights)
        u = rng.uniform(size=flat.shape)
        r, s, lam = self.max_range, self.sigma_hit, self.lambda_short
        # hit: inverse CDF of the Gaussian truncated to [0, max_range]
        lo, hi = special.ndtr(-flat / s), special.ndtr((r - flat) / s)
        hit = np.clip(flat + s * special.ndtri(lo + u * (hi - lo)), 0.0, r)
        # short: inverse CDF of the exponential truncated to [0, z*] (0 where z* = 0)
        short = -np.log1p(u * np.expm1(-lam * flat)) / lam
        maximum = np.full(flat.shape, r) if self.z_small is None else r - self.z_small * u
        rand = r * u
        out = np.choose(cause, [hit, short, maximum, rand])
        return out.reshape(e.shape)
