"""Time of flight (lecture "Time of Flight Sensors": d = v t / 2): a ping travels to the
obstacle and back, so the range is half the path the echo took.

The speed of sound is the ideal-gas speed c = sqrt(gamma R T / M) of humid air, dry air and
water vapour mixed by mole fraction: gamma from the mixture's molar heat capacities (dry air
cv = 5/2 R, water vapour cv = 3 R, each cp = cv + R) and M the mixture's molar mass; the water
vapour's mole fraction is the relative humidity times the saturation vapour pressure over the
pressure, the saturation pressure by Buck's equation (Buck 1981, "New equations for computing
vapor pressure and enhancement factor", J. Appl. Meteorol. 20(12), 1527-1532). Dry air at
20 C gives 343.2 m/s and saturated air at 20 C 344.5 m/s (humidity adds 0.4 %; the ideal
mixture leaves out dispersion and the real-gas terms of Cramer's fit, 1993, JASA 93(5),
2510-2516). The lecture's 330 m/s is dry air near 0 C (331.3 m/s).
Light: the vacuum speed over the refractive index of air (1.000293 at standard conditions).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._validation import as_float_array, as_floats, real
from ..errors import InvalidArgumentError

R = 8.314462618  # J / (mol K), molar gas constant
M_DRY = 0.0289647  # kg / mol, dry air
M_WATER = 0.01801528  # kg / mol
SPEED_OF_LIGHT = 299_792_458.0  # m / s, in vacuum
AIR_REFRACTIVE_INDEX = 1.000293
Array = npt.NDArray[np.float64]


def saturation_vapour_pressure(temperature_c: npt.ArrayLike) -> Array:
    """Buck's (1981) saturation vapour pressure over water, pascal."""
    t = np.asarray(as_float_array("temperature_c", temperature_c)).reshape(np.shape(temperature_c))
    return 611.21 * np.exp((18.678 - t / 234.5) * (t / (257.14 + t)))


def speed_of_sound(
    temperature_c: float = 20.0, relative_humidity: float = 0.0, pressure_pa: float = 101_325.0
) -> float:
    """Speed of sound in humid air, m/s (see the module notes for the formula)."""
    t, h = real("temperature_c", temperature_c), real("relative_humidity", relative_humidity)
    p = real("pressure_pa", pressure_pa)
    if not (np.isfinite(t) and -100.0 < t < 100.0):
        raise InvalidArgumentError(f"temperature_c: {t}; expected degrees Celsius in (-100, 100)")
    if not (np.isfinite(h) and 0.0 <= h <= 1.0):
        raise InvalidArgumentError(f"relative_humidity: {h}; expected a fraction in [0, 1]")
    if not (np.isfinite(p) and p > 0):
        raise InvalidArgumentError(f"pressure_pa: {p}; expected a positive pressure in pascal")
    x = h * float(saturation_vapour_pressure(t)) / p  # mole fraction of water vapour
    if x >= 1:
        raise InvalidArgumentError(
            f"pressure_pa: {p}; below the vapour pressure at {t} deg C and humidity {h}"
        )
    cv = (1 - x) * 2.5 * R + x * 3.0 * R
    gamma = (cv + R) / cv
    molar_mass = (1 - x) * M_DRY + x * M_WATER
    return float(np.sqrt(gamma * R * (t + 273.15) / molar_mass))


def wave_speed(medium: str | float = "air", **conditions: float) -> float:
    """The speed of a ping, m/s: ``"air"`` (sound, at ``conditions``: temperature_c,
    relative_humidity, pressure_pa), ``"light"`` (a laser in air), or a speed in m/s."""
    if isinstance(medium, str):
        if medium == "air":
            return speed_of_sound(**conditions)
        if medium == "light":
            return SPEED_OF_LIGHT / AIR_REFRACTIVE_INDEX
        raise InvalidArgumentError(f"medium: {medium!r}; expected 'air', 'light' or a speed")
    v = real("medium", medium)
    if not (np.isfinite(v) and v > 0):
        raise InvalidArgumentError(f"medium: {medium}; expected a positive speed in m/s")
    return v


def time_of_flight_range(
    t: npt.ArrayLike, medium: str | float = "air", **conditions: float
) -> Array:
    """Range d = v t / 2 of echoes heard ``t`` seconds after the ping (t >= 0)."""
    tt = as_floats("t", t)
    if np.any(~(tt >= 0)):
        raise InvalidArgumentError(
            f"t: {tt[~(tt >= 0)].ravel()[0]} s; expected times of flight >= 0"
        )
    with np.errstate(over="ignore"):  # inf for a time beyond any range
        return wave_speed(medium, **conditions) * tt / 2.0


def time_of_flight(d: npt.ArrayLike, medium: str | float = "air", **conditions: float) -> Array:
    """The inverse: seconds t = 2 d / v until the echo of an obstacle ``d`` metres away."""
    dd = as_floats("d", d)
    if np.any(~(dd >= 0)):
        raise InvalidArgumentError(f"d: {dd[~(dd >= 0)].ravel()[0]} m; expected ranges >= 0")
    with np.errstate(over="ignore"):  # inf for a range no echo returns from in finite time
        return 2.0 * dd / wave_speed(medium, **conditions)


def reading_duration(max_range: float, medium: str | float = "air", **conditions: float) -> float:
    """How long one reading listens: the time of flight of an echo from ``max_range``."""
    r = float(max_range)
    if not (np.isfinite(r) and r > 0):
        raise InvalidArgumentError(f"max_range: {r}; expected a positive range in metres")
    return 2.0 * r / wave_speed(medium, **conditions)
