"""A sonar ring simulator: firing schedules, their timing, and crosstalk by geometry.

Lecture "Parallel Operation": a reading out to 10 m takes 2 x 10 / 330 = 0.06 s, so a ring of 24
fired one at a time needs 1.45 s a scan; "the sensors have to be fired in parallel; this
increases the risk of crosstalk". A schedule is a list of slots, each the transducers fired
together; a slot lasts one listening window, the time of flight of an echo from max range
(:func:`~sensormodels.sonar.time_of_flight.reading_duration`). ``"sequential"`` fires one per
slot; ``"groups:K"`` fires K at once, spread evenly round the ring (transducers s, s + S, s +
2S, ... in slot s of S = ceil(N / K)), the spread that keeps them furthest apart.

Each reading is drawn from the beam mixture around its cone's z* (exact, with the specular rule
of the cone). Crosstalk: when transducers i and j fire in one slot, sound from j reaches i by
three paths: diffusely through the point P_j that echoes j's own ping (:meth:`SonarCone.echo`);
like a mirror off the wall j's axis meets (:meth:`SonarCone.surfaces`, the wall taken straight
there); and along j's axis mirrored once off that wall to the next surface, which scatters. i
hears a path if its point lies in both transducers' one-way cones and both see it; the reading
is half the path, and if it comes before i's own echo, i reports it (with the mixture's hit
noise). The one-way cone is wider than the opening: the opening is the pulse-echo (two-way)
beam, whose pattern is the square of the one-way one, so for a Gaussian beam pattern the one-way
cone at the same level is sqrt(2) times as wide (``listening``). With the nominal cone both
ways, adjacent cones of a 15-degree ring would never overlap and a straight wall's mirror point
would lie in i's cone only where i's own echo is shorter. Departure: the crosstalk paths ignore
the specular rule (whether the wall reflects towards i would need its normal at P_j).

While the robot moves, each slot fires from the pose interpolated at its firing time, and each
reading is stamped with the time its echo was heard (the firing time plus 2 z / v).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._validation import as_poses, as_vector, generator, of_type, positive
from ..errors import InvalidArgumentError
from ..geometry import compose, wrap_angle
from ..grid import OccupancyGrid
from ..models.beam import BeamParams
from ..raycast import RayCaster
from .cone import SonarCone
from .ring import SonarRing, SonarScan
from .time_of_flight import reading_duration, speed_of_sound

Array = npt.NDArray[np.float64]
Schedule = list[list[int]]


def firing_schedule(spec: str | Sequence[Sequence[int]], n: int) -> Schedule:
    """The slots of ``spec`` (``"sequential"``, ``"groups:K"`` or a list of lists of
    transducer indices) for a ring of ``n``; every transducer must fire exactly once."""
    if isinstance(spec, str):
        if spec == "sequential":
            return [[k] for k in range(n)]
        if spec.startswith("groups:"):
            try:
                k = int(spec.split(":", 1)[1])
            except ValueError:
                k = 0
            if k < 1:
                raise InvalidArgumentError(f"schedule: {spec!r}; expected 'groups:K' with K >= 1")
            slots = math.ceil(n / k)
            return [list(range(s, n, slots)) for s in range(slots)]
        raise InvalidArgumentError(
            f"schedule: {spec!r}; expected 'sequential', 'groups:K' or a list of slots"
        )
    return _checked_slots(spec, n)


def _checked_slots(spec: Sequence[Sequence[int]], n: int) -> Schedule:
    slots: Schedule = []
    fired: dict[int, int] = {}
    if isinstance(spec, str | bytes) or not isinstance(spec, Sequence | np.ndarray):
        raise InvalidArgumentError(f"schedule: {spec!r}; expected a name or slots of indices")
    for s, slot in enumerate(spec):
        slots.append([])
        if isinstance(slot, str | bytes) or not isinstance(slot, Sequence | np.ndarray):
            raise InvalidArgumentError(f"schedule: slot {s} is {slot!r}; expected indices")
        for k in slot:
            if not (isinstance(k, (int, np.integer)) and 0 <= k < n):
                raise InvalidArgumentError(
                    f"schedule: slot {s} fires {k!r}; expected transducer indices 0..{n - 1}"
                )
            if int(k) in fired:
                raise InvalidArgumentError(
                    f"schedule: transducer {k} fires twice (slots {fired[int(k)]} and {s}); "
                    "expected each transducer once a scan"
                )
            fired[int(k)] = s
            slots[-1].append(int(k))
    missing = sorted(set(range(n)) - set(fired))
    if missing:
        raise InvalidArgumentError(
            f"schedule: transducers {missing} never fire; expected each transducer once a scan"
        )
    return [slot for slot in slots if slot]


@dataclass(frozen=True)
class SimulatedRings:
    """R simulated scans of a K-ring: ``ranges``, ``z_exp`` (the own cone's z*),
    ``crosstalk`` (whether the reading is another transducer's echo), ``stamps`` (s), all
    ``(R, K)``, and ``poses`` ``(R, K, 3)``: the robot's pose when each transducer fired."""

    ranges: Array
    z_exp: Array
    crosstalk: npt.NDArray[np.bool_]
    stamps: Array
    poses: Array
    ring: SonarRing

    def scans(self) -> list[SonarScan]:
        """The readings as :class:`SonarScan` objects, with their stamps."""
        return [SonarScan(z, self.ring, t) for z, t in zip(self.ranges, self.stamps, strict=True)]

    @property
    def crosstalk_fraction(self) -> float:
        """The share of readings that are crosstalk."""
        return float(self.crosstalk.mean()) if self.crosstalk.size else 0.0


class RingSimulator:
    """Simulated readings of ``ring`` on ``grid``.

    Parameters
    ----------
    grid, ring
    mixture : BeamParams or None
        The beam mixture readings are drawn from (its max range should be the ring's); None:
        noiseless z*.
    critical_angle, beyond
        The cone's specular rule (:class:`SonarCone`); None: every surface echoes.
    speed : float
        Speed of sound, m/s (default: dry air at 20 C).
    listening : float
        The one-way cone's width over the opening (default sqrt 2, see the module notes).
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        ring: SonarRing,
        mixture: BeamParams | None = None,
        *,
        critical_angle: float | None = None,
        beyond: str = "lost",
        speed: float | None = None,
        listening: float = float(np.sqrt(2.0)),
    ) -> None:
        if not isinstance(ring, SonarRing):
            raise InvalidArgumentError(f"ring: expected a SonarRing, got {type(ring).__name__}")
        of_type("mixture", mixture, BeamParams, "BeamParams or None", optional=True)
        self.ring = ring
        self.mixture = mixture
        self.speed = speed_of_sound(20.0) if speed is None else positive("speed", speed)
        self.slot_time = reading_duration(ring.max_range, self.speed)
        self.one_way = min(positive("listening", listening) * ring.opening, 2 * np.pi)
        self.cone = SonarCone(
            grid, ring.opening, ring.max_range, critical_angle=critical_angle, beyond=beyond
        )
        self._sight = RayCaster(grid, "exact", max_range=ring.max_range)

    def scan_time(self, schedule: str | Sequence[Sequence[int]] = "sequential") -> float:
        """Seconds a full scan takes under ``schedule``: its slots times the listening window."""
        return len(firing_schedule(schedule, len(self.ring))) * self.slot_time

    def simulate(
        self,
        poses: npt.ArrayLike,
        schedule: str | Sequence[Sequence[int]] = "sequential",
        rng: np.random.Generator | int | None = None,
        *,
        stamps: npt.ArrayLike | None = None,
        start: float | None = None,
    ) -> SimulatedRings:
        """Simulated scans. Without ``stamps``, one scan from each of the R robot ``poses``
        (standing still). With ``stamps`` (s, increasing), ``poses`` is a trajectory: scans
        follow one another from ``start`` (default the first stamp) to the last stamp, each
        slot firing from the pose interpolated at its time."""
        rng = generator("rng", rng)
        slots = firing_schedule(schedule, len(self.ring))
        fire, robot = self._firing(as_poses("poses", poses), slots, stamps, start)
        shape = fire.shape
        ranges, z_exp, cross = (np.empty(shape), np.empty(shape), np.zeros(shape, dtype=bool))
        for slot in slots:
            z, e, c = self._slot(robot[:, slot], slot, rng)
            ranges[:, slot], z_exp[:, slot], cross[:, slot] = z, e, c
        heard = fire + 2 * np.minimum(ranges, self.ring.max_range) / self.speed
        return SimulatedRings(ranges, z_exp, cross, heard, robot, self.ring)

    def _firing(
        self, poses: Array, slots: Schedule, stamps: npt.ArrayLike | None, start: float | None
    ) -> tuple[Array, Array]:
        """Firing times ``(R, K)`` and robot poses ``(R, K, 3)`` of every reading."""
        k = len(self.ring)
        offset = np.empty(k)
        for s, slot in enumerate(slots):
            offset[slot] = s * self.slot_time
        if stamps is None:
            return np.tile(offset, (len(poses), 1)), np.repeat(poses[:, None, :], k, axis=1)
        t = as_vector("stamps", stamps)
        if t.size != len(poses) or t.size < 2 or np.any(np.diff(t) <= 0):
            raise InvalidArgumentError(
                f"stamps: expected {len(poses)} increasing stamps for the poses, at least 2"
            )
        t0 = t[0] if start is None else float(start)
        period = len(slots) * self.slot_time
        count = int(np.floor((t[-1] - t0) / period + 1e-9))
        fire = t0 + period * np.arange(count)[:, None] + offset[None, :]
        theta = np.unwrap(poses[:, 2])
        robot = np.stack(
            [
                np.interp(fire, t, poses[:, 0]),
                np.interp(fire, t, poses[:, 1]),
                wrap_angle(np.interp(fire, t, theta)),
            ],
            axis=-1,
        )
        return fire, robot

    def _slot(
        self, robot: Array, slot: list[int], rng: np.random.Generator
    ) -> tuple[Array, Array, npt.NDArray[np.bool_]]:
        """Readings, z* and crosstalk flags ``(R, G)`` of the G transducers of one slot."""
        r, g = robot.shape[:2]
        sensors = compose(robot.reshape(-1, 3), np.tile(self.ring.mounts[slot], (r, 1)))
        echo = self.cone.echo(sensors).reshape(r, g, 3)
        z_exp = echo[..., 0]
        own = self._draw(z_exp, rng)
        if g == 1:
            return own, z_exp, np.zeros((r, g), dtype=bool)
        heard = self._crosstalk(sensors.reshape(r, g, 3), echo)
        noisy = self._draw(heard, rng, hit_only=True)
        cross = np.isfinite(heard) & (noisy < own)
        return np.where(cross, noisy, own), z_exp, cross

    def _crosstalk(self, sensors: Array, echo: Array) -> Array:
        """``(R, G)``: the earliest reading each transducer would take from the others' pings
        (+inf where it hears none): the shorter of the diffuse path through the other's echo
        point and the mirror path off the wall the other's axis meets."""
        r, g = sensors.shape[:2]
        ii, jj = np.nonzero(~np.eye(g, dtype=bool))
        ti, tj = sensors[:, ii], sensors[:, jj]
        diffuse = self._heard_via(ti, tj, echo[:, jj, 1:])
        walls = self.cone.surfaces(sensors.reshape(-1, 3))
        wall = walls.reshape(r, g, 5)[:, jj]
        mirror = self._heard_via(ti, tj, _mirror_points(ti, tj, wall))
        far, leg = self._bounced(sensors.reshape(-1, 3), walls)
        bounce = self._heard_via(ti, tj, far.reshape(r, g, 2)[:, jj], leg.reshape(r, g)[:, jj])
        path = np.minimum(np.minimum(diffuse, mirror), bounce)
        out = np.full((r, g), np.inf)
        for k in range(g):
            out[:, k] = path[:, ii == k].min(axis=1)
        return out

    def _bounced(self, sensors: Array, walls: Array) -> tuple[Array, Array]:
        """Where each axis lands after one mirror bounce off its first wall, ``(M, 2)``, and
        the path length to there, ``(M,)``; NaN where it has no wall, normal or second wall."""
        u = np.column_stack([np.cos(sensors[:, 2]), np.sin(sensors[:, 2])])
        n = walls[:, 3:5]
        v = u - 2 * (u * n).sum(axis=1, keepdims=True) * n
        start = walls[:, 1:3] - 1e-6 * u
        ok = np.isfinite(v).all(axis=1)
        d2 = np.full(len(sensors), np.nan)
        if ok.any():
            rays = np.column_stack([start[ok], np.arctan2(v[ok, 1], v[ok, 0])])
            d2[ok] = self._sight.cast_rays(rays)
        d2[d2 >= self.ring.max_range] = np.nan
        return start + d2[:, None] * v, walls[:, 0] + d2

    def _heard_via(self, ti: Array, tj: Array, p: Array, leg: Array | None = None) -> Array:
        """Half the path T_j -> P -> T_i where P ``(..., 2)`` lies in both one-way cones and
        both see it (an exact ray from each meets a wall within 1.5 cells of P); +inf
        elsewhere. With ``leg`` (a bounced path from T_j to P), only T_i's side is checked."""
        dist = np.full(p.shape[:-1], np.inf)
        ok = np.isfinite(p).all(axis=-1)
        for t in (ti,) if leg is not None else (ti, tj):
            dx, dy = p[..., 0] - t[..., 0], p[..., 1] - t[..., 1]
            bearing = np.arctan2(dy, dx)
            ok &= np.abs(wrap_angle(np.nan_to_num(bearing) - t[..., 2])) <= self.one_way / 2
            ok &= self._sees(t, p, ok)
        dx, dy = p[..., 0] - ti[..., 0], p[..., 1] - ti[..., 1]
        ex, ey = p[..., 0] - tj[..., 0], p[..., 1] - tj[..., 1]
        half = (np.hypot(dx, dy) + (np.hypot(ex, ey) if leg is None else leg)) / 2
        dist[ok] = half[ok]
        return np.where(dist <= self.ring.max_range, dist, np.inf)

    def _sees(self, t: Array, p: Array, ok: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """Whether an exact ray from ``t`` towards ``p`` first meets a wall at p (1.5 cells)."""
        seen = np.zeros(ok.shape, dtype=bool)
        if ok.any():
            dx, dy = p[..., 0][ok] - t[..., 0][ok], p[..., 1][ok] - t[..., 1][ok]
            d = np.hypot(dx, dy)
            rays = np.column_stack([t[..., 0][ok], t[..., 1][ok], np.arctan2(dy, dx)])
            tol = 1.5 * self.cone.grid.resolution
            seen[ok] = (d > 0) & (np.abs(self._sight.cast_rays(rays) - d) <= tol)
        return seen

    def _draw(self, z_exp: Array, rng: np.random.Generator, hit_only: bool = False) -> Array:
        """Readings around ``z_exp`` from the mixture (only its hit Gaussian with
        ``hit_only``); a lost ping (z* at max range) reads max range, the time-out, and +inf
        stays +inf; without a mixture, z* itself."""
        if self.mixture is None:
            return z_exp.copy()
        finite = np.isfinite(z_exp) & (z_exp < self.ring.max_range)
        out = np.where(np.isfinite(z_exp), self.ring.max_range, np.inf)
        if hit_only:
            sigma = self.mixture.sigma_hit
            out[finite] = np.clip(z_exp[finite] + rng.normal(0, sigma, finite.sum()), 0, None)
        else:
            out[finite] = self.mixture.sample(z_exp[finite], rng)
        return out


def _mirror_points(ti: Array, tj: Array, wall: Array) -> Array:
    """The point where sound from T_j, reflected like a mirror by the wall line ``wall``
    (distance, point, normal of j's axis hit), reaches T_i; NaN where there is none."""
    px, py, nx, ny = wall[..., 1], wall[..., 2], wall[..., 3], wall[..., 4]
    side_i = (ti[..., 0] - px) * nx + (ti[..., 1] - py) * ny
    side_j = (tj[..., 0] - px) * nx + (tj[..., 1] - py) * ny
    # T_i mirrored across the wall; the path T_j -> T_i' crosses the wall at the reflection.
    mx, my = ti[..., 0] - 2 * side_i * nx, ti[..., 1] - 2 * side_i * ny
    with np.errstate(invalid="ignore", divide="ignore"):
        s = side_j / (side_j + side_i)
    ok = (side_i > 0) & (side_j > 0) & np.isfinite(s)
    out = np.full((*ti.shape[:-1], 2), np.nan)
    out[ok, 0] = (tj[..., 0] + s * (mx - tj[..., 0]))[ok]
    out[ok, 1] = (tj[..., 1] + s * (my - tj[..., 1]))[ok]
    return out
