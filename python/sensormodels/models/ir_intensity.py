"""Infrared range from intensity (lecture's list of sensors: "infrared"): an IR sensor measures
the intensity of its own light reflected back, which falls with the square of the distance,

    I = g / d*^2 + N(0, sigma^2)

with d* the range along the sensor's axis (ray cast, exact) clipped to [min_range, max_range]
(nearer, the detector saturates; farther, the reading is the background g / max_range^2) and the
gain g = emitter power x surface reflectance x optics, one number per sensor and surface.
:meth:`IrParams.range_of` inverts it, d = sqrt(g / I); :meth:`IrParams.fit` is the maximum
likelihood fit of g and sigma to intensities at known ranges (linear least squares in 1 / d^2,
exact for this model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._validation import as_floats, as_poses, as_vector, broadcast, generator, positive
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from ..geometry import compose
from ..grid import OccupancyGrid
from ..raycast import RayCaster
from .contract import Array, PartsModel


@dataclass(frozen=True)
class IrParams:
    """Gain ``gain`` (intensity x m^2), intensity noise ``sigma`` and the range limits (m)."""

    gain: float = 0.04
    sigma: float = 0.01
    min_range: float = 0.04
    max_range: float = 0.8

    def __post_init__(self) -> None:
        for name in ("gain", "sigma", "max_range"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        lo = float(self.min_range)
        if not (np.isfinite(lo) and 0 < lo < self.max_range):
            raise InvalidArgumentError(f"min_range: {lo}; expected 0 < min_range < max_range")
        object.__setattr__(self, "min_range", lo)

    def intensity(self, d: npt.ArrayLike) -> Array:
        """The noiseless intensity g / d^2 of ranges ``d`` (clipped to the limits)."""
        return self.gain / np.clip(as_floats("d", d), self.min_range, self.max_range) ** 2

    def range_of(self, intensity: npt.ArrayLike) -> Array:
        """The range sqrt(g / I) of intensities (clipped to the limits; NaN for I <= 0)."""
        i = as_floats("intensity", intensity)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.sqrt(self.gain / np.where(i > 0, i, np.nan))
        return np.clip(d, self.min_range, self.max_range)

    # Non-finite or huge inputs give NaN or -inf log densities, their meanings, not warnings.
    @np.errstate(over="ignore", invalid="ignore")
    def logpdf(self, intensity: npt.ArrayLike, d: npt.ArrayLike) -> Array:
        """log p(I | d*), broadcasting."""
        i, expected = broadcast(
            "intensity, d", as_floats("intensity", intensity), self.intensity(d)
        )
        r = (i - expected) / self.sigma
        return -0.5 * r**2 - np.log(self.sigma * np.sqrt(2 * np.pi))

    def sample(self, d: npt.ArrayLike, rng: np.random.Generator | int | None = None) -> Array:
        """Intensities for ranges ``d``."""
        rng = generator("rng", rng)
        mean = self.intensity(d)
        return mean + rng.normal(0.0, self.sigma, mean.shape)

    @classmethod
    def fit(
        cls,
        intensity: npt.ArrayLike,
        d: npt.ArrayLike,
        min_range: float = 0.04,
        max_range: float = 0.8,
    ) -> FitResult[IrParams]:
        """Maximum likelihood g and sigma from intensities at true ranges ``d`` (within the
        limits: readings at ranges outside them are dropped and counted in ``skipped``)."""
        i, dd = as_vector("intensity", intensity), as_vector("d", d)
        if i.shape != dd.shape:
            raise ShapeError(f"intensity, d: {i.size} intensities for {dd.size} ranges")
        keep = (dd >= min_range) & (dd <= max_range)
        if keep.sum() < 2:
            raise InvalidArgumentError("d: fewer than 2 ranges within the limits to fit")
        x = 1.0 / dd[keep] ** 2
        gain = float((x * i[keep]).sum() / (x * x).sum())
        sigma = float(np.sqrt(np.mean((i[keep] - gain * x) ** 2)))
        params = cls(gain, max(sigma, 1e-12), min_range, max_range)
        trace = [float(params.logpdf(i[keep], dd[keep]).mean())]
        return FitResult(params, True, 1, trace, skipped=int((~keep).sum()))


@dataclass(frozen=True)
class IrScan:
    """Intensities ``(K,)`` of K IR sensors at ``mounts`` ``(K, 3)`` (robot frame); NaN: no
    reading."""

    intensity: Array
    mounts: Array

    def __post_init__(self) -> None:
        i = as_vector("intensity", self.intensity, finite=False)
        m = as_poses("mounts", self.mounts)
        if len(m) != i.size:
            raise ShapeError(f"mounts: {len(m)} mounts for {i.size} intensities")
        object.__setattr__(self, "intensity", i)
        object.__setattr__(self, "mounts", m)


class IrModel(PartsModel):
    """:class:`IrParams` bound to a grid: each sensor's d* cast exactly along its axis from the
    pose composed with its mount, scored by p(I | d*)."""

    measurement = IrScan

    def __init__(self, grid: OccupancyGrid, params: IrParams) -> None:
        if not isinstance(params, IrParams):
            raise InvalidArgumentError(f"params: expected IrParams, got {type(params).__name__}")
        self.params = params
        self.caster = RayCaster(grid, "exact", max_range=params.max_range)

    def _usable(self, measurement: IrScan) -> tuple[np.ndarray, dict[str, int]]:
        ok = np.isfinite(measurement.intensity)
        return np.flatnonzero(ok), {"invalid": int((~ok).sum())}

    def expected_ranges(self, mounts: Array, poses: Array, sensor_pose: Array) -> Array:
        """d* ``(N, K)`` of sensors at ``mounts`` from robot poses."""
        m = compose(sensor_pose, mounts).reshape(-1, 3)
        poses = as_poses("poses", poses)
        rays = compose(np.repeat(poses, len(m), axis=0), np.tile(m, (len(poses), 1)))
        return self.caster.cast_rays(rays).reshape(len(poses), len(m))

    def log_parts(
        self, measurement: IrScan, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        d = self.expected_ranges(measurement.mounts[use], poses, sensor_pose)
        return self.params.logpdf(measurement.intensity[use][None, :], d)
