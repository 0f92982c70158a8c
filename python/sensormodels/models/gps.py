"""GPS: a position fix in a local planar frame, Gaussian about the antenna's position, with
outliers (multipath, a bad constellation; lecture's list of sensors: "GPS").

A fix z of an antenna at a = pose ∘ sensor_pose (its offset on the robot) is the mixture

    p(z | x) = (1 - z_outlier) N(z; a, sigma^2 I) + z_outlier U(disc of outlier_radius about a)

which integrates to 1 over the plane. :func:`to_local` maps latitude / longitude to the local
east-north plane about a reference point. :meth:`GpsParams.fit` is the EM of the mixture
(sigma from the weighted squared residuals over two dimensions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._validation import as_float_array, as_floats, generator, positive, real, same_shape
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from .contract import Array, PartsModel

WGS84_A = 6_378_137.0  # m, semi-major axis
WGS84_F = 1 / 298.257223563
#: An outlier disc wider than the Earth means nothing (and its area overflows past 1e154 m).
EARTH_RADIUS = WGS84_A


def to_local(lat: npt.ArrayLike, lon: npt.ArrayLike, origin: tuple[float, float]) -> Array:
    """East-north metres ``(..., 2)`` of WGS84 degrees about ``origin`` (lat, lon): the
    ellipsoid's meridian and prime-vertical radii of curvature at the origin (a local tangent
    plane; its error grows with the square of the distance, about 1 cm at 1 km from origin
    at mid latitudes)."""
    o = as_float_array("origin", origin)
    if o.shape != (2,) or not (np.isfinite(o).all() and abs(o[0]) <= 90):
        raise InvalidArgumentError(f"origin: {origin!r}; expected (lat, lon) in degrees")
    lat0, lon0 = np.radians(o[0]), np.radians(o[1])
    e2 = WGS84_F * (2 - WGS84_F)
    w = 1 - e2 * np.sin(lat0) ** 2
    meridian = WGS84_A * (1 - e2) / w**1.5
    prime = WGS84_A / np.sqrt(w)
    lat_ = as_floats("lat", lat)
    lon_ = as_floats("lon", lon)
    for name, v, most in (("lat", lat_, 90.0), ("lon", lon_, 360.0)):
        if (np.abs(v[np.isfinite(v)]) > most).any():
            raise InvalidArgumentError(f"{name}: expected degrees within +-{most:g}")
    if lat_.shape != lon_.shape:
        raise ShapeError(f"lat, lon: shapes {lat_.shape} and {lon_.shape}; expected the same")
    dlat, dlon = np.radians(lat_) - lat0, np.radians(lon_) - lon0
    return np.stack([dlon * prime * np.cos(lat0), dlat * meridian], axis=-1)


@dataclass(frozen=True)
class GpsParams:
    """Fix noise ``sigma`` (m, per axis), outlier weight ``z_outlier`` and the radius of the
    outliers' disc, ``outlier_radius`` (m)."""

    sigma: float = 2.0
    z_outlier: float = 0.05
    outlier_radius: float = 50.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", positive("sigma", self.sigma))
        radius = positive("outlier_radius", self.outlier_radius)
        if radius > EARTH_RADIUS:
            raise InvalidArgumentError(f"outlier_radius: {radius} m; expected at most 6378 km")
        object.__setattr__(self, "outlier_radius", radius)
        w = real("z_outlier", self.z_outlier)
        if not (np.isfinite(w) and 0.0 <= w < 1.0):
            raise InvalidArgumentError(f"z_outlier: {w}; expected a weight in [0, 1)")
        object.__setattr__(self, "z_outlier", w)

    # Non-finite or huge inputs give NaN or -inf log densities, their meanings, not warnings.
    @np.errstate(over="ignore", invalid="ignore")
    def logpdf(self, residual: npt.ArrayLike) -> Array:
        """log p of fixes ``residual`` ``(..., 2)`` metres from the antenna."""
        r2 = (as_float_array("residual", residual) ** 2).sum(axis=-1)
        s2 = self.sigma**2
        hit = np.log1p(-self.z_outlier) - np.log(2 * np.pi * s2) - r2 / (2 * s2)
        if self.z_outlier == 0:
            return hit
        inside = r2 <= self.outlier_radius**2
        out = np.where(inside, np.log(self.z_outlier / (np.pi * self.outlier_radius**2)), -np.inf)
        return np.logaddexp(hit, out)

    def sample(self, antenna: npt.ArrayLike, rng: np.random.Generator | int | None = None) -> Array:
        """Fixes ``(..., 2)`` for antenna positions ``(..., 2)``."""
        rng = generator("rng", rng)
        a = as_floats("antenna", antenna)
        if a.shape[-1:] != (2,):
            raise ShapeError(f"antenna: shape {a.shape}; expected (..., 2) east, north")
        n = a.shape[:-1]
        hit = a + rng.normal(0.0, self.sigma, a.shape)
        radius = self.outlier_radius * np.sqrt(rng.uniform(size=n))
        angle = rng.uniform(-np.pi, np.pi, n)
        out = a + np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)
        return np.where((rng.uniform(size=n) < self.z_outlier)[..., None], out, hit)

    @classmethod
    def fit(
        cls,
        fixes: npt.ArrayLike,
        antenna: npt.ArrayLike,
        outlier_radius: float = 50.0,
        max_iterations: int = 200,
        tolerance: float = 1e-10,
    ) -> FitResult[GpsParams]:
        """EM fit of sigma and z_outlier to ``fixes`` and true antenna positions ``(M, 2)``;
        fixes beyond ``outlier_radius`` are dropped and counted in ``skipped``."""
        fixes_, antenna_ = as_float_array("fixes", fixes), as_float_array("antenna", antenna)
        same_shape("fixes, antenna", fixes_, antenna_)
        res = fixes_ - antenna_
        if res.ndim != 2 or res.shape[1] != 2:
            raise ShapeError(f"fixes: expected (M, 2) positions, got shape {res.shape}")
        r2 = (res**2).sum(axis=1)
        keep = np.sqrt(r2) <= cls(outlier_radius=outlier_radius).outlier_radius  # checked
        res, r2 = res[keep], r2[keep]
        params, trace = cls(float(np.sqrt(np.median(r2) / 2)) + 1e-9, 0.1, outlier_radius), []
        for _ in range(int(max_iterations)):
            s2 = params.sigma**2
            hit = np.log1p(-params.z_outlier) - np.log(2 * np.pi * s2) - r2 / (2 * s2)
            e = np.exp(hit - params.logpdf(res))
            sigma = float(np.sqrt((e * r2).sum() / (2 * e.sum())))
            params = cls(sigma, float(np.clip(1 - e.mean(), 0.0, 1 - 1e-12)), outlier_radius)
            trace.append(float(params.logpdf(res).mean()))
            if len(trace) > 1 and abs(trace[-1] - trace[-2]) < tolerance:
                return FitResult(params, True, len(trace), trace, skipped=int((~keep).sum()))
        return FitResult(params, False, len(trace), trace, skipped=int((~keep).sum()))


@dataclass(frozen=True)
class GpsFix:
    """One fix (east, north) in metres of the local frame (NaN: no fix)."""

    east: float
    north: float


class GpsModel(PartsModel):
    """p(z | x) of :class:`GpsParams` as a measurement model of a :class:`GpsFix`; the
    antenna's offset on the robot is ``sensor_pose``. No map."""

    measurement = GpsFix

    def __init__(self, params: GpsParams) -> None:
        if not isinstance(params, GpsParams):
            raise InvalidArgumentError(f"params: expected GpsParams, got {type(params).__name__}")
        self.params = params

    def _usable(self, measurement: GpsFix) -> tuple[np.ndarray, dict[str, int]]:
        ok = bool(np.isfinite([measurement.east, measurement.north]).all())
        return np.arange(int(ok)), {"invalid": int(not ok)}

    def log_parts(
        self, measurement: GpsFix, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        if use.size == 0:
            return np.zeros((len(poses), 0))
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        ax = poses[:, 0] + c * sensor_pose[0] - s * sensor_pose[1]
        ay = poses[:, 1] + s * sensor_pose[0] + c * sensor_pose[1]
        res = np.column_stack([measurement.east - ax, measurement.north - ay])
        return self.params.logpdf(res)[:, None]
