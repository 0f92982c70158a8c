"""Readers of real sonar logs (``../shared/data/sonar/SOURCES.md`` says what each holds):

- :func:`read_sonar_bag`: a ROS bag of a ROSAria Pioneer, its ring as sensor_msgs/PointCloud
  (one point per transducer in the robot frame; the reading is the distance from the
  transducer, 5 m = no echo; points at (0, 0) are transducers that are not live) and the
  nav_msgs/Odometry of the same stamps;
- :func:`read_udacity8`: the 8-sonar text log (``t r1..r8`` in mm, 5110 = no echo) with its
  pose file (``t x y theta`` in mm and 0.1 deg);
- :func:`read_scitos`: the UCI wall-following readings of a SCITOS G5's 24-ring (metres, a
  class label a row, no poses).

Every reader counts what it leaves out in the log's ``notes``; a malformed line is an error
naming the file and line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError
from ..sonar.ring import SonarLog, SonarRing
from .ros_odometry import ODOMETRY, stamp, yaw
from .text_table import read_numbers

POINT_CLOUD = "sensor_msgs/msg/PointCloud"


def _topic(path: Path, topics: dict[str, str], kind: str, topic: str | None) -> str:
    found = sorted(t for t, k in topics.items() if k == kind)
    if topic is not None:
        if topics.get(topic) != kind:
            raise FileFormatError(path, f"topic {topic!r} is not a {kind} topic of the bag")
        return topic
    if len(found) != 1:
        raise FileFormatError(path, f"expected one {kind} topic, found {found or 'none'}; pass it")
    return found[0]


def read_sonar_bag(
    path: str | Path,
    ring: SonarRing | None = None,
    sonar_topic: str | None = None,
    odometry_topic: str | None = None,
) -> SonarLog:
    """The ring's readings and the odometry at their stamps (nearest odometry message) of a
    ROSAria bag; ``ring`` defaults to the Pioneer 3-DX front ring (the first points)."""
    from rosbags.highlevel import AnyReader

    path, ring = Path(path), ring or SonarRing.pioneer3dx_front()
    try:
        with AnyReader([path]) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            sonar = _topic(path, topics, POINT_CLOUD, sonar_topic)
            odom = _topic(path, topics, ODOMETRY, odometry_topic)
            chosen = [c for c in reader.connections if c.topic in (sonar, odom)]
            messages = [
                (c.topic, reader.deserialize(raw, c.msgtype))
                for c, _, raw in reader.messages(connections=chosen)
            ]
    except FileFormatError:
        raise
    except Exception as exc:  # rosbags raises its own types for broken bags
        why = f"rosbags cannot read this bag ({type(exc).__name__}: {exc})"
        raise FileFormatError(path, why) from None
    clouds = [m for t, m in messages if t == sonar]
    odometry = [m for t, m in messages if t == odom]
    return _sonar_log(path, ring, clouds, odometry)


def _sonar_log(path: Path, ring: SonarRing, clouds: list[Any], odometry: list[Any]) -> SonarLog:
    k = len(ring)
    ranges, stamps, dead = [], [], 0
    for m in clouds:
        p = np.array([(q.x, q.y) for q in m.points], dtype=float)
        if len(p) < k:
            raise FileFormatError(path, f"a PointCloud of {len(p)} points for a ring of {k}")
        dead += int(np.all(p[k:] == 0, axis=1).sum())
        ranges.append(np.hypot(p[:k, 0] - ring.mounts[:, 0], p[:k, 1] - ring.mounts[:, 1]))
        stamps.append(stamp(m.header))
    t = np.array(stamps)
    poses = None
    notes = [f"{dead} points of transducers beyond the ring's {k} (all at (0, 0)) left out"]
    if odometry:
        ot = np.array([stamp(m.header) for m in odometry])
        pose = np.array(
            [
                (m.pose.pose.position.x, m.pose.pose.position.y, yaw(m.pose.pose.orientation))
                for m in odometry
            ]
        )
        nearest = np.abs(ot[None, :] - t[:, None]).argmin(axis=1)
        poses = pose[nearest]
        notes.append(
            f"odometry matched by stamp: largest gap {np.abs(ot[nearest] - t).max():.3f} s"
        )
    z = np.array(ranges).reshape(-1, k)
    z[z >= ring.max_range - 1e-6] = np.inf  # 5.0 m means no echo
    return SonarLog(ring, z, t, poses, str(path), notes=tuple(notes))


#: The 8-sonar log's mounting angles (deg) as given upstream, each at the robot's centre (the
#: log gives no offsets), 20-degree beams, 5.11 m meaning no echo.
UDACITY8_ANGLES = (-90.0, -37.5, -22.5, -7.5, 7.5, 22.5, 37.5, 90.0)


def read_udacity8(measurements: str | Path, poses: str | Path) -> SonarLog:
    """The 8-sonar log and its poses (matched by time stamp, exactly)."""
    mpath, ppath = Path(measurements), Path(poses)
    m, p = read_numbers(mpath, 9), read_numbers(ppath, 4)
    mounts = np.column_stack([np.zeros(8), np.zeros(8), np.radians(UDACITY8_ANGLES)])
    ring = SonarRing(mounts, np.radians(20.0), 5.11, 0.0, "udacity-8")
    stamps = {t: k for k, t in enumerate(p[:, 0])}
    rows = [stamps.get(t) for t in m[:, 0]]
    missing = sum(r is None for r in rows)
    if missing:
        raise FileFormatError(ppath, f"{missing} measurement stamps have no pose")
    pose = p[[r for r in rows if r is not None]]
    poses_si = np.column_stack([pose[:, 1] / 1000, pose[:, 2] / 1000, np.radians(pose[:, 3] / 10)])
    z = m[:, 1:] / 1000
    z[m[:, 1:] >= 5110] = np.inf
    notes = ("stamps as logged (the upstream gives no unit)",)
    return SonarLog(ring, z, m[:, 0], poses_si, str(mpath), notes=notes)


def read_scitos(path: str | Path) -> SonarLog:
    """The UCI SCITOS G5 readings (comma separated, 24 ranges and a label a row; a header line
    of names is skipped)."""
    path = Path(path)
    ring = SonarRing.scitos_g5()
    rows, labels, header = [], [], 0
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        parts = [v.strip() for v in line.split(",")]
        if not line.strip():
            continue
        if parts[0].upper().startswith("S") and n == 1:
            header = 1
            continue
        if len(parts) != 25:
            raise FileFormatError(
                path, f"expected 24 ranges and a label, got {len(parts)} fields", n
            )
        try:
            rows.append([float(v) for v in parts[:24]])
        except ValueError:
            raise FileFormatError(path, f"expected 24 ranges, got {parts[:24]}", n) from None
        labels.append(parts[24])
    if not rows:
        raise FileFormatError(path, "no readings")
    z = np.array(rows)
    z[z >= ring.max_range] = np.inf
    notes = ("a header line of names skipped",) if header else ()
    return SonarLog(ring, z, None, None, str(path), labels, notes)
