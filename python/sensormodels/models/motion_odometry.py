"""The odometry motion model, [PR] Tables 5.5 (``motion_model_odometry``) and 5.6
(``sample_motion_model_odometry``), in the Rust core.

The odometry's motion between two scans is read as a rotation, a translation and a rotation,
each perturbed by zero-mean Gaussian noise whose variance grows with the motion: alpha1 rot^2 +
alpha2 trans^2 for the rotations, alpha3 trans^2 + alpha4 (rot1^2 + rot2^2) for the translation.
A motion is given as the pose of the odometry's end in the frame of its start (what
:meth:`sensormodels.ScanLog.odometry_motion` returns). Two deviations from [PR], as nav2_amcl
makes them: a motion under 1 cm (a turn on the spot, with the odometry's jitter) has no heading
of its own, so all of its turn is rot2; in the variances a rotation counts by its distance to 0
or to pi, so that reversing is not noise of a half turn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core, presets
from .._validation import as_pose, as_poses


@dataclass(frozen=True)
class OdometryMotionModel:
    """[PR] Table 5.6's noise parameters alpha1 .. alpha4 (nav2_amcl's defaults 0.2 each),
    validated by the core once: the model is its own parameter object (it binds to nothing)."""

    control = "(dx, dy, dtheta)"

    alpha1: float = presets.NAV2["alpha1"]
    alpha2: float = presets.NAV2["alpha2"]
    alpha3: float = presets.NAV2["alpha3"]
    alpha4: float = presets.NAV2["alpha4"]
    core: Any = field(init=False, repr=False, compare=False, hash=False)
    """The core's validated copy of the alphas, which every call into the core takes."""

    def __post_init__(self) -> None:
        for k in range(1, 5):
            object.__setattr__(self, f"alpha{k}", float(getattr(self, f"alpha{k}")))
        object.__setattr__(
            self, "core", _core.OdometryNoise(self.alpha1, self.alpha2, self.alpha3, self.alpha4)
        )

    def sample(
        self,
        poses: npt.ArrayLike,
        motion: npt.ArrayLike,
        rng: np.random.Generator | int | None = None,
    ) -> np.ndarray:
        """Each pose ``(N, 3)`` moved by ``motion`` with its own noise draw; ``rng`` (a seed or
        a numpy Generator) makes the draw reproducible."""
        gen = np.random.default_rng(rng)
        seed = int(gen.integers(0, 2**63))
        p = as_poses("poses", poses)
        out: np.ndarray = _core.odometry_sample(self.core, p, list(as_pose("motion", motion)), seed)
        return out

    def logpdf(
        self, before: npt.ArrayLike, after: npt.ArrayLike, motion: npt.ArrayLike
    ) -> np.ndarray:
        """log p(after | motion, before) for paired poses ``(N, 3)``."""
        out: np.ndarray = _core.odometry_logpdf(
            self.core,
            as_poses("before", before),
            as_poses("after", after),
            list(as_pose("motion", motion)),
        )
        return out

    def propagate(
        self, poses: npt.ArrayLike, u: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """:meth:`sample` with the motion as the filter's step ``u`` = (dx, dy, dtheta)."""
        return self.sample(poses, u, rng)
