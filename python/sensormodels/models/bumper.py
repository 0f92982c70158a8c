"""Bumpers and tactile sensors (lecture's list of sensors: "contact sensors: bumpers"): each
segment of the robot's footprint reports contact or not.

Segment k touches the map at pose x if any point of its edge, pushed out by ``margin``, lies in
an occupied cell (the footprint against the grid; unknown cells are not obstacles). The switch
is noisy:

    p(b_k = 1 | touching) = 1 - false_negative,    p(b_k = 1 | not touching) = false_positive.

:meth:`BumperParams.fit` is the maximum likelihood estimate of both rates from readings with
known contact (the frequencies; add-one smoothing keeps them off 0 and 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._validation import as_bools, as_poses, broadcast, generator, of_type, positive, real
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from ..geometry import compose
from ..grid import CellState, OccupancyGrid
from .contract import Array, PartsModel


def _rate(name: str, v: float) -> float:
    v = real(name, v)
    if not (np.isfinite(v) and 0.0 < v < 1.0):
        raise InvalidArgumentError(f"{name}: {v}; expected a probability in (0, 1)")
    return v


@dataclass(frozen=True)
class BumperParams:
    """The switch's error rates, each in (0, 1)."""

    false_positive: float = 0.01
    false_negative: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "false_positive", _rate("false_positive", self.false_positive))
        object.__setattr__(self, "false_negative", _rate("false_negative", self.false_negative))

    def logpdf(self, pressed: npt.ArrayLike, touching: npt.ArrayLike) -> Array:
        """log p(b | touching), broadcasting booleans."""
        b, t = broadcast(
            "pressed, touching", as_bools("pressed", pressed), as_bools("touching", touching)
        )
        p_on = np.where(t, 1 - self.false_negative, self.false_positive)
        return np.log(np.where(b, p_on, 1 - p_on))

    def sample(
        self, touching: npt.ArrayLike, rng: np.random.Generator | int | None = None
    ) -> npt.NDArray[np.bool_]:
        """Switch states for true contacts."""
        rng = generator("rng", rng)
        t = as_bools("touching", touching)
        p_on = np.where(t, 1 - self.false_negative, self.false_positive)
        return rng.uniform(size=t.shape) < p_on

    @classmethod
    def fit(cls, pressed: npt.ArrayLike, touching: npt.ArrayLike) -> FitResult[BumperParams]:
        """The rates' maximum likelihood (add-one smoothed) from states and true contacts."""
        b, t = as_bools("pressed", pressed).ravel(), as_bools("touching", touching).ravel()
        if b.shape != t.shape:
            raise ShapeError(f"pressed, touching: {b.size} states for {t.size} contacts")
        fp = (np.sum(b & ~t) + 1) / (np.sum(~t) + 2)
        fn = (np.sum(~b & t) + 1) / (np.sum(t) + 2)
        params = cls(float(fp), float(fn))
        return FitResult(params, True, 1, [float(params.logpdf(b, t).mean())])


@dataclass(frozen=True)
class Footprint:
    """Bumper segments as points along their edges, ``segments[k]`` ``(P_k, 2)`` in the robot
    frame, already pushed out by the contact margin."""

    segments: tuple[Array, ...]

    @classmethod
    def circular(
        cls,
        radius: float = 0.25,
        arcs: tuple[tuple[float, float], ...] = ((0.0, np.pi / 3), (-np.pi / 3, 0.0)),
        margin: float = 0.01,
        spacing: float = 0.005,
    ) -> Footprint:
        """Segments of a round robot: each arc (from, to) radians, sampled every ``spacing``
        metres at ``radius + margin`` (default: a front bumper of two 60-degree halves)."""
        r = positive("radius", radius) + real("margin", margin)
        if not (np.isfinite(r) and r > 0):
            raise InvalidArgumentError(f"radius + margin: {r}; expected a positive radius")
        spacing = positive("spacing", spacing)
        if spacing < r * 1e-6:
            raise InvalidArgumentError(f"spacing: {spacing} m; expected 1e-6 of the radius or more")
        segments = []
        for lo, hi in arcs:
            n = max(2, int(np.ceil(abs(hi - lo) * r / spacing)) + 1)
            a = np.linspace(lo, hi, n)
            segments.append(np.column_stack([r * np.cos(a), r * np.sin(a)]))
        return cls(tuple(segments))


@dataclass(frozen=True)
class BumperReading:
    """Which segments report contact, ``(K,)`` booleans."""

    pressed: npt.NDArray[np.bool_]


class BumperModel(PartsModel):
    """:class:`BumperParams` with a :class:`Footprint` on a grid: p(b | x, m) per segment."""

    measurement = BumperReading

    def __init__(self, grid: OccupancyGrid, footprint: Footprint, params: BumperParams) -> None:
        of_type("grid", grid, OccupancyGrid, "OccupancyGrid")
        of_type("footprint", footprint, Footprint, "Footprint")
        if not isinstance(params, BumperParams):
            raise InvalidArgumentError(
                f"params: expected BumperParams, got {type(params).__name__}"
            )
        self.grid, self.footprint, self.params = grid, footprint, params
        self._occupied = grid.state == CellState.OCCUPIED

    def touching(self, poses: npt.ArrayLike, sensor_pose: Array | None = None) -> Array:
        """``(N, K)``: whether each segment touches an occupied cell at each pose."""
        p = as_poses("poses", poses)
        mount = np.zeros(3) if sensor_pose is None else sensor_pose
        out = np.zeros((len(p), len(self.footprint.segments)), dtype=bool)
        frame = compose(p, mount)
        for k, seg in enumerate(self.footprint.segments):
            c, s = np.cos(frame[:, 2:3]), np.sin(frame[:, 2:3])
            x = frame[:, 0:1] + c * seg[:, 0] - s * seg[:, 1]
            y = frame[:, 1:2] + s * seg[:, 0] + c * seg[:, 1]
            cells = np.floor(self.grid.world_to_cell(np.stack([x, y], -1).reshape(-1, 2)))
            cells = cells.astype(int)
            on = self.grid.contains(cells)
            hit = np.zeros(len(cells), dtype=bool)
            hit[on] = self._occupied[cells[on, 1], cells[on, 0]]
            out[:, k] = hit.reshape(len(p), -1).any(axis=1)
        return out

    def _usable(self, measurement: BumperReading) -> tuple[np.ndarray, dict[str, int]]:
        b = np.asarray(measurement.pressed)
        if b.shape != (len(self.footprint.segments),):
            raise ShapeError(
                f"pressed: {b.shape}; expected ({len(self.footprint.segments)},) switch states"
            )
        return np.arange(b.size), {}

    def log_parts(
        self, measurement: BumperReading, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        touching = self.touching(poses, sensor_pose)[:, use]
        return self.params.logpdf(np.asarray(measurement.pressed)[use][None, :], touching)
