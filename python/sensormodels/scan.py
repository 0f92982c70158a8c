"""Laser scans after sensor_msgs/LaserScan, with the REP-117 meaning of readings, and logs of them
(:class:`ScanLog`: many scans of one geometry with their poses and odometry)."""

from __future__ import annotations

import enum
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from ._validation import as_float_array, as_floats, as_vector, count, positive, real
from .errors import InvalidArgumentError, ShapeError
from .geometry import compose, end_points, inverse, relative


class BeamClass(enum.IntEnum):
    """What a reading means (ROS REP-117), as returned by :func:`classify`."""

    VALID = 0
    """A finite reading in [range_min, range_max)."""
    INVALID = 1
    """NaN, or a finite reading below range_min: an erroneous measurement."""
    NO_RETURN = 2
    """+inf, or a finite reading at or beyond range_max: nothing returned within range."""
    TOO_CLOSE = 3
    """-inf: a detection too close to the sensor to measure."""


def _check_geometry(
    angle_min: float, angle_increment: float, range_min: float, range_max: float
) -> None:
    """A scan's bearings and valid interval (sensor_msgs/LaserScan's fields), each a float."""
    for name, value in (("angle_min", angle_min), ("angle_increment", angle_increment)):
        if not np.isfinite(value):
            raise InvalidArgumentError(f"{name}: {value}; expected a finite number")
    if abs(angle_increment) > 2 * np.pi:
        raise InvalidArgumentError(
            f"angle_increment: {angle_increment}; expected at most a turn (2 pi) in size"
        )
    if not (np.isfinite(range_min) and 0 <= range_min < range_max):
        raise InvalidArgumentError(
            f"range_min, range_max: ({range_min}, {range_max}); "
            "expected 0 <= range_min < range_max (range_min finite)"
        )


def classify(ranges: npt.ArrayLike, range_min: float, range_max: float) -> np.ndarray:
    """Classify readings per REP-117; returns an int8 array of :class:`BeamClass` codes.

    Drivers that predate REP-117 report "no return" as a reading at ``range_max`` (or a magic
    number above it, like CARMEN's 81.83 m) and errors as a reading below ``range_min`` (often
    0.0), so finite readings outside the interval take those meanings.
    """
    r = as_floats("ranges", ranges)
    range_min, range_max = real("range_min", range_min), real("range_max", range_max)
    _check_geometry(0.0, 0.0, range_min, range_max)
    out = np.full(r.shape, BeamClass.VALID, dtype=np.int8)
    with np.errstate(invalid="ignore"):
        out[np.isnan(r) | (np.isfinite(r) & (r < range_min))] = BeamClass.INVALID
        out[r >= range_max] = BeamClass.NO_RETURN
    out[r == -np.inf] = BeamClass.TOO_CLOSE
    return out


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One planar laser scan, field for field as sensor_msgs/LaserScan (SI units).

    Parameters
    ----------
    ranges : (K,) array, metres
        REP-117 readings: NaN invalid, +inf no return, -inf too close.
    angle_min : float
        Bearing of the first beam in the sensor frame, radians (counter-clockwise, 0 ahead).
    angle_increment : float
        Angle between consecutive beams, radians (non-zero).
    range_min, range_max : float
        The sensor's valid interval, metres.
    intensities : (K,) array, optional
    stamp : float, optional
        Time of the first beam, seconds.
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float = 0.0
    range_max: float = np.inf
    intensities: np.ndarray | None = None
    stamp: float | None = None
    angles: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ranges = as_vector("ranges", self.ranges, finite=False)
        ranges.setflags(write=False)
        object.__setattr__(self, "ranges", ranges)
        for name in ("angle_min", "angle_increment", "range_min", "range_max"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        _check_geometry(self.angle_min, self.angle_increment, self.range_min, self.range_max)
        if self.angle_increment == 0 and ranges.size > 1:
            raise InvalidArgumentError("angle_increment: 0 for several beams; expected non-zero")
        if self.intensities is not None:
            intensities = as_vector("intensities", self.intensities, finite=False)
            if intensities.shape != ranges.shape:
                raise ShapeError(
                    f"intensities: {intensities.shape[0]} values for {ranges.shape[0]} ranges"
                )
            object.__setattr__(self, "intensities", intensities)
        angles = self.angle_min + self.angle_increment * np.arange(ranges.shape[0])
        angles.setflags(write=False)
        object.__setattr__(self, "angles", angles)

    @classmethod
    def from_angles(
        cls, ranges: npt.ArrayLike, angles: npt.ArrayLike, **kwargs: float | None
    ) -> LaserScan:
        """A scan from ranges and evenly spaced bearings; refuses mismatched lengths."""
        r = as_vector("ranges", ranges, finite=False)
        a = as_vector("angles", angles)
        if a.shape != r.shape:
            raise ShapeError(f"ranges: {r.shape[0]} ranges for {a.shape[0]} angles")
        increment = float(a[1] - a[0]) if a.size > 1 else 0.0
        if a.size > 2 and not np.allclose(np.diff(a), increment, rtol=0, atol=1e-9):
            raise InvalidArgumentError("angles: expected evenly spaced bearings (LaserScan)")
        start = float(a[0]) if a.size else 0.0  # an empty scan is a scan
        return cls(ranges=r, angle_min=start, angle_increment=increment, **kwargs)  # type: ignore[arg-type]

    @property
    def angle_max(self) -> float:
        """Bearing of the last beam, radians."""
        return float(self.angle_min + self.angle_increment * max(self.ranges.shape[0] - 1, 0))

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def classify(self) -> np.ndarray:
        """:class:`BeamClass` code of every beam."""
        return classify(self.ranges, self.range_min, self.range_max)


def spread(indices: np.ndarray, max_beams: int | None) -> tuple[np.ndarray, int]:
    """At most ``max_beams`` of ``indices``, evenly spread over them (AMCL's ``max_beams``), and
    how many were left out."""
    if max_beams is None:
        return indices, 0
    max_beams = count("max_beams", max_beams)
    if indices.size <= max_beams:
        return indices, 0
    kept = indices[np.linspace(0, indices.size - 1, max_beams).round().astype(int)]
    return kept, int(indices.size - max_beams)


def robot_end_points(
    scan: LaserScan, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """The end points ``(K', 2)`` of ``scan``'s valid readings in its robot frame (the mounting
    pose composed), and the indices of their beams."""
    beams = np.flatnonzero(scan.classify() == BeamClass.VALID)
    points = end_points(scan.ranges[beams], scan.angles[beams], (0.0, 0.0, 0.0), sensor_pose)
    return points[0], beams


@dataclass(frozen=True, eq=False)
class ScanLog:
    """M scans of K beams sharing one geometry, with optional poses and raw odometry.

    Attributes
    ----------
    ranges : (M, K) float64, metres
        REP-117 readings (no-return codes of the source already mapped onto +inf).
    angle_min, angle_increment, range_min, range_max : float
        The LaserScan geometry every scan shares.
    stamps : (M,) float64, seconds
    poses : (M, 3) float64 or None
        Reference robot pose at each scan: in CARMEN "corrected" logs the SLAM-corrected pose.
    odometry_start, odometry_end : (M, 3) float64 or None
        The raw odometry readings [PR] Table 5.6 takes as u_t = (x̄_{t-1}, x̄_t) for the motion
        from scan t-1 to scan t; row 0 is NaN (no motion before the first scan).
    velocities : (M, 2) float64 or None
        The velocities (v m/s, w rad/s) the odometry reported at each scan (its last reading
        before the scan: CARMEN's ODOM tv, rv), for the velocity motion model
        (:meth:`velocity_controls`); NaN where none was reported.
    sensor_pose : (3,) float64
        The laser's mounting pose on the robot.
    pose_kind : {"corrected", "tracked", "odometry", None}
        What ``poses`` are: a corrected reference trajectory, poses tracked on a map by a
        filter (:func:`sensormodels.tuning.tune`), raw odometry, or absent.
    source : str
        The file read.
    skipped : dict
        Records not used, by kind, with their counts: nothing is dropped unreported.
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    stamps: np.ndarray
    poses: np.ndarray | None = None
    odometry_start: np.ndarray | None = None
    odometry_end: np.ndarray | None = None
    velocities: np.ndarray | None = None
    sensor_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pose_kind: str | None = None
    source: str = ""
    skipped: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("ranges", "stamps", "poses", "odometry_start", "odometry_end", "velocities"):
            value = getattr(self, name)
            # Float arrays stay as they are (a reader's float32 ranges are not copied).
            floats = isinstance(value, np.ndarray) and value.dtype.kind == "f"
            if not floats and (value is not None or name == "ranges"):
                object.__setattr__(self, name, as_float_array(name, value))
        if self.ranges.ndim != 2:
            raise ShapeError(f"ranges: shape {self.ranges.shape}; expected (scans, beams)")
        for name in ("angle_min", "angle_increment", "range_min", "range_max"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        _check_geometry(self.angle_min, self.angle_increment, self.range_min, self.range_max)
        m = self.ranges.shape[0]
        for name, width in (
            ("stamps", None),
            ("poses", 3),
            ("odometry_start", 3),
            ("odometry_end", 3),
            ("velocities", 2),
        ):
            value = getattr(self, name)
            if value is None:
                continue
            if value.ndim != (1 if width is None else 2) or value.shape[0] != m:
                raise ShapeError(f"{name}: shape {value.shape} for {m} scans")
            if width is not None and value.shape[1] != width:
                raise ShapeError(f"{name}: shape {value.shape}; expected ({m}, {width})")

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def beams(self) -> int:
        """Beams per scan, K."""
        return int(self.ranges.shape[1])

    @property
    def angles(self) -> np.ndarray:
        """(K,) beam bearings in the sensor frame, radians."""
        return self.angle_min + self.angle_increment * np.arange(self.beams)

    def scan(self, index: int) -> LaserScan:
        """Scan ``index`` as a :class:`LaserScan`."""
        index = count("index", index, minimum=-len(self))
        if index >= len(self):
            raise InvalidArgumentError(f"index: {index}; the log has {len(self)} scans")
        return LaserScan(
            ranges=self.ranges[index],
            angle_min=self.angle_min,
            angle_increment=self.angle_increment,
            range_min=self.range_min,
            range_max=self.range_max,
            stamp=float(self.stamps[index]),
        )

    def __iter__(self) -> Iterator[LaserScan]:
        return (self.scan(i) for i in range(len(self)))

    def classify(self) -> np.ndarray:
        """(M, K) :class:`~sensormodels.scan.BeamClass` codes."""
        return classify(self.ranges, self.range_min, self.range_max)

    def odometry_motion(self) -> np.ndarray:
        """(M, 3) raw odometry motion into each scan, in the frame of ``odometry_start``.

        Row t is ``relative(odometry_start[t], odometry_end[t])``; row 0 is NaN.
        """
        if self.odometry_start is None or self.odometry_end is None:
            raise InvalidArgumentError(f"{self.source}: this log has no odometry")
        motion = np.full((len(self), 3), np.nan)
        ok = np.isfinite(self.odometry_start).all(axis=1) & np.isfinite(self.odometry_end).all(
            axis=1
        )
        if ok.any():
            motion[ok] = relative(self.odometry_start[ok], self.odometry_end[ok])
        return motion

    def velocity_controls(self, max_dt: float = 1.0) -> np.ndarray:
        """(M, 3) controls (v, w, dt) of the velocity motion model ([PR] Table 5.3) into each
        scan: the mean of the velocities reported at scan t-1 and at scan t, held for the
        time between their stamps. Row 0, and rows whose dt is not in (0, ``max_dt``] s
        (a log's stamps can repeat or jump) or whose velocities are missing, are NaN."""
        if self.velocities is None:
            raise InvalidArgumentError(f"{self.source}: this log reports no velocities")
        max_dt = positive("max_dt", max_dt)
        out = np.full((len(self), 3), np.nan)
        dt = np.diff(self.stamps)
        ok = (dt > 0) & (dt <= max_dt) & np.isfinite(self.velocities).all(axis=1)[1:]
        ok &= np.isfinite(self.velocities).all(axis=1)[:-1]
        mean = (self.velocities[1:] + self.velocities[:-1]) / 2
        out[1:][ok] = np.column_stack([mean[ok], dt[ok]])
        return out

    def velocity_status(self) -> str:
        """``"present"``, or ``"absent"`` where the log reports no velocities or only zeros
        (the corrected CARMEN logs write tv = rv = 0 on every ODOM)."""
        v = self.velocities
        if v is None or not np.isfinite(v).any() or not (np.abs(v[np.isfinite(v)]) > 0).any():
            return "absent"
        return "present"

    def odometry_status(self) -> str:
        """``"present"``, or ``"absent"`` where the log has no odometry or its odometry never
        moves: 90 % or more of the motions into the scans zero (1e-9) while the reference
        poses (where the log has them) move on most of those steps. Some logs carry ODOM
        lines that only repeat the corrected pose (an anchor and nothing after it), which
        read as odometry that stands still while the robot drives."""
        if self.odometry_start is None or self.odometry_end is None:
            return "absent"
        motion = self.odometry_motion()
        finite = np.isfinite(motion).all(axis=1)
        still = finite & (np.abs(motion) < 1e-9).all(axis=1)
        if not finite.any():
            return "absent"
        if still.sum() < 0.9 * finite.sum():
            return "present"
        if self.poses is None:
            return "absent"
        steps = np.flatnonzero(still[1:]) + 1
        moved = np.hypot(*(self.poses[steps, :2] - self.poses[steps - 1, :2]).T) > 0.01
        return "absent" if moved.mean() > 0.5 else "present"

    def select(self, indices: Sequence[int] | np.ndarray | slice) -> ScanLog:
        """The log restricted to some scans (in the given order)."""
        try:
            pick = np.arange(len(self))[indices]
            if pick.ndim != 1:
                raise IndexError("one index; expected a sequence of them")
        except (IndexError, TypeError, ValueError) as exc:
            raise InvalidArgumentError(
                f"indices: expected integer indices below {len(self)}, a boolean mask or a slice"
                f" ({exc})"
            ) from None

        def take(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[pick]

        return replace(
            self,
            ranges=self.ranges[pick],
            stamps=self.stamps[pick],
            poses=take(self.poses),
            odometry_start=take(self.odometry_start),
            odometry_end=take(self.odometry_end),
            velocities=take(self.velocities),
        )


def key_to_raw(corrected: ScanLog, raw: ScanLog) -> np.ndarray:
    """The raw log's scan index (M,) of each scan of ``corrected``, by identical ranges (a
    corrected log keeps its scans' ranges but not the raw ipc_timestamps the relations key
    on); -1 where no raw scan has them. Where several raw scans have the same ranges, the
    first after the previous match is taken (the logs run in the same order)."""
    if raw.beams != corrected.beams:
        raise InvalidArgumentError(
            f"{corrected.source}: {corrected.beams} beams, the raw log {raw.beams}; expected the "
            "same laser"
        )
    where: dict[bytes, list[int]] = {}
    for k, row in enumerate(raw.ranges):
        where.setdefault(np.ascontiguousarray(row).tobytes(), []).append(k)
    out, last = np.full(len(corrected), -1), -1
    for k, row in enumerate(corrected.ranges):
        hits = where.get(np.ascontiguousarray(row).tobytes(), [])
        later = [h for h in hits if h > last]
        if hits:
            out[k] = later[0] if later else hits[0]
            last = int(out[k])
    return out


def raw_robot_poses(corrected: ScanLog, raw: ScanLog) -> np.ndarray:
    """``corrected``'s poses (M, 3) as poses of ``raw``'s robot: each scan's laser where the
    corrected log puts it, carried on the raw log's mount. The two can differ: the corrected
    Freiburg 079 log writes the laser's pose, its raw log the robot's with the laser 4 cm
    behind (``sensormodels.io.carmen``)."""
    if corrected.poses is None:
        raise InvalidArgumentError(f"{corrected.source}: no poses")
    return compose(compose(corrected.poses, corrected.sensor_pose), inverse(raw.sensor_pose))


def with_poses_of(raw: ScanLog, corrected: ScanLog) -> ScanLog:
    """The scans of ``raw`` (a log with odometry only, as a robot recorded it) that ``corrected``
    also holds (:func:`key_to_raw`), with the corrected log's poses (on the raw log's robot,
    :func:`raw_robot_poses`): what a raw log can be learned from. An error if none is
    shared."""
    if corrected.poses is None or corrected.pose_kind != "corrected":
        raise InvalidArgumentError(
            f"{corrected.source}: not a corrected log (poses: {corrected.pose_kind})"
        )
    keys = key_to_raw(corrected, raw)
    kept = keys >= 0
    if not kept.any():
        raise InvalidArgumentError(
            f"{corrected.source}: none of its {len(corrected)} scans is a scan of {raw.source}"
        )
    out = raw.select(keys[kept])
    skipped = {**out.skipped, "scans without a corrected pose": len(raw) - int(kept.sum())}
    poses = raw_robot_poses(corrected, raw)[kept]
    return replace(out, poses=poses, pose_kind="corrected", skipped=skipped)
