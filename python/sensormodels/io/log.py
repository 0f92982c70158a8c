"""A log of laser scans with their poses and odometry, whatever file it came from."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import relative
from ..scan import LaserScan, classify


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
    sensor_pose : (3,) float64
        The laser's mounting pose on the robot.
    pose_kind : {"corrected", "odometry", None}
        What ``poses`` are: a corrected reference trajectory, raw odometry, or absent.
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
    sensor_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pose_kind: str | None = None
    source: str = ""
    skipped: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        m = self.ranges.shape[0]
        for name in ("stamps", "poses", "odometry_start", "odometry_end"):
            value = getattr(self, name)
            if value is not None and value.shape[0] != m:
                raise InvalidArgumentError(f"{name}: {value.shape[0]} rows for {m} scans")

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

    def select(self, indices: Sequence[int] | np.ndarray | slice) -> ScanLog:
        """The log restricted to some scans (in the given order)."""
        pick = np.arange(len(self))[indices]

        def take(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[pick]

        return replace(
            self,
            ranges=self.ranges[pick],
            stamps=self.stamps[pick],
            poses=take(self.poses),
            odometry_start=take(self.odometry_start),
            odometry_end=take(self.odometry_end),
        )


def read_log(path: str | Path, **options: object) -> ScanLog:
    """Read a log of laser scans: CARMEN (``.log``, ``.log.gz``, ``.clf``) or a ROS bag.

    ``options`` go to :func:`sensormodels.io.carmen.read_carmen` or
    :func:`sensormodels.io.bag.read_bag`.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: log not found")
    if path.is_dir() or path.suffix in (".bag", ".db3", ".mcap"):
        from .bag import read_bag

        return read_bag(path, **options)  # type: ignore[arg-type]
    from .carmen import read_carmen

    return read_carmen(path, **options)  # type: ignore[arg-type]
