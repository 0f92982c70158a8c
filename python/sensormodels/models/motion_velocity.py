"""The velocity motion model, [PR] Tables 5.1 (``motion_model_velocity``) and 5.3
(``sample_motion_model_velocity``), in the Rust core.

A control (v, w) held for dt moves the robot on a circle of radius v / w; the executed
velocities are the commanded ones plus zero-mean Gaussian noise of variance alpha1 v^2 + alpha2
w^2 (v) and alpha3 v^2 + alpha4 w^2 (w), and a final turn gamma of variance alpha5 v^2 + alpha6
w^2 lets the heading leave the circle. Departures from [PR] (see the Rust module): a turn rate
below 1e-9 rad/s is a straight line, and the inverse recovers v with the signed radius (Table
5.1's v takes the sign of the swept angle, wrong for a forward right turn). The density is
Table 5.1's product of the three control-noise densities (over the controls, not normalised
over poses).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_float_array, as_poses, generator, positive, real
from ..errors import InvalidArgumentError, ShapeError


@dataclass(frozen=True)
class VelocityMotionModel:
    """[PR] Table 5.3's noise parameters alpha1 .. alpha6, validated by the core once: the model
    is its own parameter object (it binds to nothing)."""

    control = "(v, w, dt)"

    alpha1: float = 0.1
    alpha2: float = 0.01
    alpha3: float = 0.01
    alpha4: float = 0.1
    alpha5: float = 0.01
    alpha6: float = 0.01
    core: Any = field(init=False, repr=False, compare=False, hash=False)
    """The core's validated copy of the alphas, which every call into the core takes."""

    def __post_init__(self) -> None:
        alphas = [real(f"alpha{k}", getattr(self, f"alpha{k}")) for k in range(1, 7)]
        for k, a in enumerate(alphas, start=1):
            object.__setattr__(self, f"alpha{k}", a)
        object.__setattr__(self, "core", _core.VelocityNoise(alphas))

    def sample(
        self,
        poses: npt.ArrayLike,
        control: tuple[float, float],
        dt: float,
        rng: np.random.Generator | int | None = None,
    ) -> np.ndarray:
        """Each pose ``(N, 3)`` moved by ``control`` = (v, w) for ``dt`` seconds with its own
        noise draw; ``rng`` (a seed or a numpy Generator) makes the draw reproducible."""
        seed = int(generator("rng", rng).integers(0, 2**63))
        v, w = _control(control)
        out: np.ndarray = _core.velocity_sample(
            self.core, as_poses("poses", poses), (v, w), positive("dt", dt), seed
        )
        return out

    def propagate(
        self, poses: npt.ArrayLike, u: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """:meth:`sample` with the control as the filter's step ``u`` = (v, w, dt)."""
        u_ = as_float_array("u", u)
        if u_.shape != (3,):
            raise ShapeError(f"u: shape {u_.shape}; expected (v, w, dt)")
        v, w, dt = (float(c) for c in u_)
        return self.sample(poses, (v, w), dt, rng)

    def logpdf(
        self, before: npt.ArrayLike, after: npt.ArrayLike, control: tuple[float, float], dt: float
    ) -> np.ndarray:
        """log p(after | control, before) for paired poses ``(N, 3)``."""
        v, w = _control(control)
        out: np.ndarray = _core.velocity_logpdf(
            self.core,
            as_poses("before", before),
            as_poses("after", after),
            (v, w),
            positive("dt", dt),
        )
        return out

    @staticmethod
    def controls(before: npt.ArrayLike, after: npt.ArrayLike, dt: float) -> np.ndarray:
        """``(N, 3)`` velocities (v, w, gamma) that move each pose of ``before`` to ``after``
        in ``dt`` ([PR] Table 5.1, lines 2-8, with the signed radius)."""
        out: np.ndarray = _core.velocity_controls(
            as_poses("before", before), as_poses("after", after), positive("dt", dt)
        )
        return out


def _control(control: npt.ArrayLike) -> tuple[float, float]:
    """The control (v, w) as two finite floats."""
    c = as_float_array("control", control)
    if c.shape != (2,) or not np.isfinite(c).all():
        raise InvalidArgumentError(f"control: {control!r}; expected (v, w), two finite numbers")
    return float(c[0]), float(c[1])
