"""A ring of ultrasound transducers and one round of its readings.

Lecture "Parallel Operation": "given a 15 degrees opening angle, 24 sensors are needed to cover
the whole 360 degrees area around the robot". :class:`SonarRing` is the hardware: each
transducer's mounting pose on the robot, the opening angle of its cone and its range limits.
:class:`SonarScan` is one reading of each transducer, in the ring's order.

Readings follow REP-117 as :class:`~sensormodels.LaserScan` does: +inf or >= max_range means no
echo (a max reading), NaN, negative or below min_range is invalid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .._validation import as_float_array, as_poses, as_vector, count, real
from ..errors import InvalidArgumentError, ShapeError
from ..scan import classify

Array = npt.NDArray[np.float64]

#: The lecture's transducer: a 15 degree cone out to 10 m.
OPENING = np.radians(15.0)
MAX_RANGE = 10.0

# ARIA's Pioneer 3-DX sonar geometry (x mm, y mm, heading deg): the 8 front transducers, as
# ../shared/data/sonar/SOURCES.md gives them for the ROSAria bag.
_P3DX_FRONT = [
    (69, 136, 90),
    (114, 119, 50),
    (148, 78, 30),
    (166, 27, 10),
    (166, -27, -10),
    (148, -78, -30),
    (114, -119, -50),
    (69, -136, -90),
]


#: A ring larger than any built (real ones have 8 to 32): past it ``n`` is a mistake, not a ring.
MAX_TRANSDUCERS = 10_000


def check_opening(opening: float) -> float:
    """An opening angle in (0, 2 pi) radians, or an error naming ``opening``."""
    a = real("opening", opening)
    if not (np.isfinite(a) and 0.0 < a < 2 * np.pi):
        raise InvalidArgumentError(
            f"opening: {np.degrees(a):.6g} deg; expected an opening angle in (0, 360) deg"
        )
    return a


@dataclass(frozen=True)
class SonarRing:
    """Transducers at ``mounts`` ``(K, 3)`` (robot frame), each a cone of full ``opening``
    radians, reading ``min_range`` to ``max_range`` metres."""

    mounts: Array
    opening: float = OPENING
    max_range: float = MAX_RANGE
    min_range: float = 0.0
    name: str = "ring"

    def __post_init__(self) -> None:
        mounts = as_float_array("mounts", self.mounts)
        if mounts.ndim != 2 or mounts.shape[0] == 0:
            raise InvalidArgumentError(
                f"mounts: shape {mounts.shape}; expected (K, 3) with at least one transducer"
            )
        mounts = as_poses("mounts", mounts)
        object.__setattr__(self, "mounts", mounts)
        object.__setattr__(self, "opening", check_opening(self.opening))
        lo, hi = real("min_range", self.min_range), real("max_range", self.max_range)
        if not (np.isfinite(hi) and hi > 0):
            raise InvalidArgumentError(f"max_range: {hi}; expected a positive range in metres")
        if not (np.isfinite(lo) and 0 <= lo < hi):
            raise InvalidArgumentError(f"min_range: {lo}; expected 0 <= min_range < {hi}")
        object.__setattr__(self, "max_range", hi)
        object.__setattr__(self, "min_range", lo)

    def __len__(self) -> int:
        return int(self.mounts.shape[0])

    @classmethod
    def uniform(
        cls,
        n: int = 24,
        *,
        radius: float = 0.2,
        opening: float = OPENING,
        max_range: float = MAX_RANGE,
        min_range: float = 0.0,
    ) -> SonarRing:
        """``n`` transducers evenly spaced on a circle of ``radius``, the first facing ahead,
        counter-clockwise (the lecture's 24 x 15 deg ring by default)."""
        n = count("n", n)
        if n > MAX_TRANSDUCERS:
            raise InvalidArgumentError(f"n: {n}; expected at most {MAX_TRANSDUCERS} transducers")
        radius = real("radius", radius)
        if not (np.isfinite(radius) and radius >= 0):
            raise InvalidArgumentError(f"radius: {radius}; expected a finite radius >= 0")
        a = 2 * np.pi * np.arange(n) / n
        mounts = np.column_stack([radius * np.cos(a), radius * np.sin(a), a])
        return cls(mounts, opening, max_range, min_range, f"uniform-{int(n)}")

    @classmethod
    def pioneer3dx_front(cls) -> SonarRing:
        """The Pioneer 3-DX's 8 front transducers (ARIA geometry), 0.1-5 m, 15 deg cones."""
        g = np.asarray(_P3DX_FRONT, dtype=float)
        mounts = np.column_stack([g[:, 0] / 1000, g[:, 1] / 1000, np.radians(g[:, 2])])
        return cls(mounts, OPENING, 5.0, 0.1, "pioneer3dx-front")

    @classmethod
    def scitos_g5(cls) -> SonarRing:
        """A SCITOS G5 style ring: 24 transducers 15 deg apart, US1 ahead then clockwise (as
        the UCI wall-following data numbers them), 5 m. The ring's radius, 0.25 m, is this
        project's assumption: the data set does not give it."""
        a = -np.radians(15.0) * np.arange(24)
        mounts = np.column_stack([0.25 * np.cos(a), 0.25 * np.sin(a), a])
        return cls(mounts, OPENING, 5.0, 0.0, "scitos-g5")


@dataclass(frozen=True)
class SonarScan:
    """One reading per transducer of ``ring`` (metres, REP-117), with optional ``stamps``
    (seconds, the time each echo was heard)."""

    ranges: Array
    ring: SonarRing
    stamps: Array | None = None
    _classes: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.ring, SonarRing):
            kind = type(self.ring).__name__
            raise InvalidArgumentError(f"ring: expected a SonarRing, got {kind}")
        z = as_vector("ranges", self.ranges, finite=False)
        if z.size != len(self.ring):
            raise ShapeError(f"ranges: {z.size} readings for a ring of {len(self.ring)}")
        object.__setattr__(self, "ranges", z)
        if self.stamps is not None:
            s = as_vector("stamps", self.stamps)
            if s.size != z.size:
                raise ShapeError(f"stamps: {s.size} stamps for {z.size} readings")
            object.__setattr__(self, "stamps", s)
        object.__setattr__(self, "_classes", classify(z, self.ring.min_range, self.ring.max_range))

    def classify(self) -> Array:
        """Each reading's :class:`~sensormodels.BeamClass` (REP-117)."""
        return self._classes.copy()

    def __len__(self) -> int:
        return int(self.ranges.size)

    @property
    def mounts(self) -> Array:
        """Each reading's transducer pose on the robot, ``(K, 3)``."""
        return self.ring.mounts

    @property
    def angles(self) -> Array:
        """Each reading's axis heading on the robot, ``(K,)``."""
        return np.ascontiguousarray(self.ring.mounts[:, 2])


@dataclass(frozen=True)
class SonarLog:
    """A log of sonar scans of one ring: ``ranges`` ``(M, K)``, their ``stamps`` (s, or None),
    the robot's ``poses`` ``(M, 3)`` when known (odometry or a reference), where it came from,
    per-scan ``labels`` where the log has them, and what the reader left out (``notes``)."""

    ring: SonarRing
    ranges: Array
    stamps: Array | None
    poses: Array | None
    source: str
    labels: list[str] | None = None
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def scans(self) -> list[SonarScan]:
        """Each row as a :class:`SonarScan`."""
        return [SonarScan(z, self.ring) for z in self.ranges]

    def no_echo_share(self) -> float:
        """The share of readings with no echo (at or beyond max range)."""
        return float(np.mean(self.ranges >= self.ring.max_range))
