"""Wheel encoders of a differential drive (lecture's list of sensors: "wheel encoders"): ticks
to odometry, and the motion they measure with wheel slip.

Over one step the encoders count ticks (n_l, n_r); each wheel rolled d = 2 pi r n / ticks per
revolution. With the wheels a ``wheel_base`` b apart the robot drove the arc of length
s = (d_l + d_r) / 2 turning by dtheta = (d_r - d_l) / b, which moves it, in its frame at the start,
to x = R sin dtheta, y = R (1 - cos dtheta) with R = s / dtheta (a straight line for
dtheta = 0). That is :meth:`WheelEncoderModel.odometry`.

Slip: each wheel's true travel differs from the encoder's by a zero-mean Gaussian of standard
deviation ``slip`` |d| + ``floor``; :meth:`~WheelEncoderModel.propagate` samples it and
:meth:`~WheelEncoderModel.logpdf` is its density, the wheel travels recovered exactly from the
pose pair (a differential drive cannot move sideways: the density is of the two wheel travels,
the lateral part of a pose change is not scored).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from scipy import optimize

from .._validation import as_float_array, as_pose, as_poses, generator, positive
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from ..geometry import compose, relative, wrap_angle

Array = npt.NDArray[np.float64]


def _arc(d_left: Array, d_right: Array, base: float) -> Array:
    """The motion ``(..., 3)`` of wheel travels in the robot's frame at the start."""
    s, turn = (d_left + d_right) / 2, (d_right - d_left) / base
    small = np.abs(turn) < 1e-9
    safe = np.where(small, 1.0, turn)
    x = np.where(small, s, s / safe * np.sin(turn))
    y = np.where(small, s * turn / 2, s / safe * (1 - np.cos(turn)))
    return np.stack([x, y, turn], axis=-1)


def _travels(motion: Array, base: float) -> tuple[Array, Array]:
    """The wheel travels of the arc from the start to ``motion`` ``(N, 3)``: the exact inverse
    of :func:`_arc` for motions on an arc."""
    chord = np.hypot(motion[:, 0], motion[:, 1]) * np.sign(motion[:, 0] + (motion[:, 0] == 0))
    turn = wrap_angle(motion[:, 2])
    half = turn / 2
    factor = np.where(np.abs(half) < 1e-9, 1.0, half / np.sin(np.where(half == 0, 1, half)))
    s = chord * factor
    return s - base * turn / 2, s + base * turn / 2


@dataclass(frozen=True)
class WheelEncoderModel:
    """A differential drive's encoders: ``ticks_per_revolution``, ``wheel_radius`` (m),
    ``wheel_base`` (m, between the wheels), and the slip model's ``slip`` (a fraction of each
    wheel's travel) and ``floor`` (m)."""

    control = "(ticks_left, ticks_right)"
    ticks_per_revolution: float = 2048.0
    wheel_radius: float = 0.05
    wheel_base: float = 0.3
    slip: float = 0.02
    floor: float = 0.001

    def __post_init__(self) -> None:
        for name in ("ticks_per_revolution", "wheel_radius", "wheel_base", "floor"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        slip = float(self.slip)
        if not (np.isfinite(slip) and slip >= 0):
            raise InvalidArgumentError(f"slip: {slip}; expected a fraction >= 0")
        object.__setattr__(self, "slip", slip)

    def travel(self, ticks: npt.ArrayLike) -> Array:
        """Metres rolled for tick counts."""
        t = as_float_array("ticks", ticks)
        return 2 * np.pi * self.wheel_radius * t / self.ticks_per_revolution

    def odometry(self, ticks: npt.ArrayLike) -> Array:
        """The motion ``(..., 3)`` in the start frame of ticks ``(..., 2)`` (left, right)."""
        d = self.travel(ticks)
        if d.shape[-1:] != (2,):
            raise InvalidArgumentError(f"ticks: shape {d.shape}; expected (..., 2) left, right")
        return _arc(d[..., 0], d[..., 1], self.wheel_base)

    def dead_reckoning(self, ticks: npt.ArrayLike, start: npt.ArrayLike = (0, 0, 0)) -> Array:
        """Poses ``(T + 1, 3)`` integrated from ``start`` over tick steps ``(T, 2)``."""
        steps = self.odometry(np.atleast_2d(ticks))
        if steps.ndim != 2:
            raise ShapeError(f"ticks: shape {(*steps.shape[:-1], 2)}; expected (T, 2) tick steps")
        poses = [as_pose("start", start)]
        for m in steps:
            poses.append(compose(poses[-1], m))
        return np.array(poses)

    def _sd(self, d: Array) -> Array:
        return self.slip * np.abs(d) + self.floor

    def propagate(
        self, poses: npt.ArrayLike, u: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> Array:
        """Each pose ``(N, 3)`` moved by the ticks ``u`` = (left, right), each wheel with its
        own slip."""
        rng = generator("rng", rng)
        p = as_poses("poses", poses)
        d = self.travel(u)
        if d.shape != (2,):
            raise InvalidArgumentError(f"u: shape {d.shape}; expected (ticks_left, ticks_right)")
        slipped = d + rng.normal(0.0, 1.0, (len(p), 2)) * self._sd(d)
        return compose(p, _arc(slipped[:, 0], slipped[:, 1], self.wheel_base))

    def slips(self, before: npt.ArrayLike, after: npt.ArrayLike, u: npt.ArrayLike) -> Array:
        """The wheel slips ``(N, 2)`` (true travel less the encoders') of paired poses."""
        a, b = as_poses("before", before), as_poses("after", after)
        if a.shape != b.shape:
            raise InvalidArgumentError(f"after: {len(b)} poses for {len(a)} before")
        left, right = _travels(relative(a, b).reshape(-1, 3), self.wheel_base)
        travel = self.travel(u)
        if travel.shape not in ((2,), (len(a), 2)):
            raise ShapeError(f"u: shape {travel.shape}; expected ({len(a)}, 2) ticks")
        return np.column_stack([left, right]) - travel

    def fit(
        self, before: npt.ArrayLike, after: npt.ArrayLike, ticks: npt.ArrayLike
    ) -> FitResult[WheelEncoderModel]:
        """Maximum likelihood ``slip`` and ``floor`` from true pose pairs ``(N, 3)`` and their
        ticks ``(N, 2)`` (the geometry kept): the slips' Gaussians, sd = slip |d| + floor, a
        two-parameter optimisation in log space (no closed form). Each step must turn by less
        than pi: a pose pair cannot tell a larger turn."""
        t = as_float_array("ticks", ticks)
        a, b = as_poses("before", before), as_poses("after", after)
        if t.shape != (len(a), 2):
            raise InvalidArgumentError(f"ticks: shape {t.shape}; expected ({len(a)}, 2)")
        left, right = _travels(relative(a, b).reshape(-1, 3), self.wheel_base)
        travel = self.travel(t)
        err, d = (np.column_stack([left, right]) - travel).ravel(), np.abs(travel).ravel()

        def nll(x: Array) -> float:
            sd = np.exp(x[0]) * d + np.exp(x[1])
            return float(np.mean(0.5 * (err / sd) ** 2 + np.log(sd)))

        x0 = np.log([max(self.slip, 1e-4), self.floor])
        result = optimize.minimize(nll, x0, method="Nelder-Mead", options={"xatol": 1e-8})
        slip, floor = (float(v) for v in np.exp(result.x))
        fitted = replace(self, slip=slip, floor=floor)
        return FitResult(fitted, bool(result.success), int(result.nit), [-float(result.fun)])

    def logpdf(self, before: npt.ArrayLike, after: npt.ArrayLike, u: npt.ArrayLike) -> Array:
        """log p(wheel travels of before -> after | ticks u): the two slips' Gaussians."""
        sd = self._sd(self.travel(u))
        e = self.slips(before, after, u) / sd
        with np.errstate(invalid="ignore"):  # infinite ticks: NaN, no travel to compare
            return (-0.5 * e**2 - np.log(sd * np.sqrt(2 * np.pi))).sum(axis=1)
