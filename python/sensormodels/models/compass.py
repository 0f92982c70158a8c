"""A compass: the robot's heading, with von Mises noise and outliers from local magnetic
disturbance (steel in walls and floors, motors; lecture's list of sensors: "compass").

A reading phi of a robot at heading theta, the compass mounted at heading offset
``sensor_pose[2]``, is the mixture

    p(phi | theta) = (1 - z_outlier) VM(phi; theta + offset, kappa) + z_outlier / (2 pi)

of a von Mises of concentration kappa (circular standard deviation sqrt(-2 log A(kappa)),
A = I1 / I0) about the true heading plus the declination-like ``offset``, and a uniform over the
circle for disturbed readings. It integrates to 1 over any interval of length 2 pi.
:meth:`CompassParams.fit` is the EM of this mixture (responsibilities with the weights, as the
beam model's corrected EM; kappa's M-step the exact root of A(kappa) = the weighted mean
resultant length; the offset the weighted circular mean).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import optimize, special

from .._validation import as_floats, as_vector, broadcast, generator, positive, real, same_shape
from ..errors import InvalidArgumentError
from ..fit import FitResult
from ..geometry import wrap_angle
from .contract import Array, PartsModel


def _weight(name: str, w: float) -> float:
    w = real(name, w)
    if not (np.isfinite(w) and 0.0 <= w < 1.0):
        raise InvalidArgumentError(f"{name}: {w}; expected a weight in [0, 1)")
    return w


def log_von_mises(x: Array, kappa: float) -> Array:
    """log VM(x; 0, kappa), stable for large kappa (i0e)."""
    return kappa * (np.cos(x) - 1.0) - np.log(2 * np.pi * special.i0e(kappa))


@dataclass(frozen=True)
class CompassParams:
    """Concentration ``kappa`` (1/rad^2 for large kappa), outlier weight ``z_outlier`` and
    heading ``offset`` (radians, added to the true heading)."""

    kappa: float = 400.0
    z_outlier: float = 0.05
    offset: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kappa", positive("kappa", self.kappa))
        object.__setattr__(self, "z_outlier", _weight("z_outlier", self.z_outlier))
        off = float(self.offset)
        if not np.isfinite(off):
            raise InvalidArgumentError(f"offset: {off}; expected a finite angle")
        object.__setattr__(self, "offset", off)

    # Non-finite or huge inputs give NaN or -inf log densities, their meanings, not warnings.
    @np.errstate(over="ignore", invalid="ignore")
    def logpdf(self, phi: npt.ArrayLike, heading: npt.ArrayLike) -> Array:
        """log p(phi | heading), broadcasting."""
        phi_, heading_ = broadcast(
            "phi, heading", as_floats("phi", phi), as_floats("heading", heading)
        )
        x = wrap_angle(phi_ - heading_ - self.offset)
        hit = np.log1p(-self.z_outlier) + log_von_mises(x, self.kappa)
        if self.z_outlier == 0:
            return hit
        return np.logaddexp(hit, np.log(self.z_outlier / (2 * np.pi)))

    def sample(self, heading: npt.ArrayLike, rng: np.random.Generator | int | None = None) -> Array:
        """Readings for each true heading."""
        rng = generator("rng", rng)
        h = as_floats("heading", heading)
        hit = h + self.offset + rng.vonmises(0.0, self.kappa, h.shape)
        out = np.where(
            rng.uniform(size=h.shape) < self.z_outlier, rng.uniform(-np.pi, np.pi, h.shape), hit
        )
        return wrap_angle(out)

    @classmethod
    def fit(
        cls,
        phi: npt.ArrayLike,
        heading: npt.ArrayLike,
        max_iterations: int = 200,
        tolerance: float = 1e-10,
    ) -> FitResult[CompassParams]:
        """EM fit to readings ``phi`` and true headings (see the module notes)."""
        phi_, heading_ = as_vector("phi", phi), as_vector("heading", heading)
        same_shape("phi, heading", phi_, heading_)
        x = wrap_angle(phi_ - heading_)
        params, trace = cls(kappa=10.0, z_outlier=0.1, offset=0.0), []
        for _ in range(int(max_iterations)):
            hit = np.log1p(-params.z_outlier) + log_von_mises(x - params.offset, params.kappa)
            e = np.exp(hit - params.logpdf(x, 0.0))
            offset = float(np.arctan2((e * np.sin(x)).sum(), (e * np.cos(x)).sum()))
            r = float((e * np.cos(x - offset)).sum() / e.sum())
            params = cls(_kappa_for(r), float(np.clip(1 - e.mean(), 0.0, 1 - 1e-12)), offset)
            trace.append(float(params.logpdf(x, 0.0).mean()))
            if len(trace) > 1 and abs(trace[-1] - trace[-2]) < tolerance:
                return FitResult(params, True, len(trace), trace)
        return FitResult(params, False, len(trace), trace)


def _kappa_for(r: float) -> float:
    """The kappa with A(kappa) = I1(kappa) / I0(kappa) = r."""
    r = min(max(r, 1e-6), 1 - 1e-9)
    f = lambda k: special.i1e(k) / special.i0e(k) - r  # noqa: E731
    return float(optimize.brentq(f, 1e-9, 1e9, xtol=1e-12, rtol=1e-12))


@dataclass(frozen=True)
class CompassReading:
    """One compass heading, radians (NaN: no reading)."""

    heading: float


class CompassModel(PartsModel):
    """p(phi | x) of :class:`CompassParams` as a measurement model of a :class:`CompassReading`
    (one part; a NaN reading scores nothing). No map: the heading is the pose's."""

    measurement = CompassReading

    def __init__(self, params: CompassParams) -> None:
        if not isinstance(params, CompassParams):
            raise InvalidArgumentError(
                f"params: expected CompassParams, got {type(params).__name__}"
            )
        self.params = params

    def _usable(self, measurement: CompassReading) -> tuple[np.ndarray, dict[str, int]]:
        ok = np.isfinite(measurement.heading)
        return np.arange(int(ok)), {"invalid": int(not ok)}

    def log_parts(
        self, measurement: CompassReading, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        if use.size == 0:
            return np.zeros((len(poses), 0))
        heading = poses[:, 2] + sensor_pose[2]
        return self.params.logpdf(measurement.heading, heading)[:, None]
