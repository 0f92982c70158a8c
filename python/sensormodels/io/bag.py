"""sensor_msgs/LaserScan topics of ROS1 and ROS2 bags, with the robot's odometry, through
``rosbags``.

ROS2 bags (a directory with ``metadata.yaml``) and standard ROS1 2.0 bags are read by
``rosbags``' ``AnyReader``, message by message. With the scans come the odometry (a
nav_msgs/Odometry topic, else the odom -> base transforms of ``/tf``), interpolated at each scan's
stamp into the log's odometry (and its poses, of kind ``odometry``), and the laser's mounting
pose (the base -> laser transform of ``/tf`` or ``/tf_static``; the identity where the scans are
in the base frame). A ROS1 bag that ``rosbags`` refuses (a non-standard index, or the pre-2.0
``#ROSRECORD V1.2`` format) is read record by record from its chunks
(:mod:`sensormodels.io.ros1_records`), scans only, and the log's ``notes`` say so and why.
Messages are deserialised by ``rosbags`` either way.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError, InvalidArgumentError
from ..scan import ScanLog
from .files import as_file_error
from .ros1_records import read_raw_messages
from .ros_odometry import (
    ODOMETRY,
    TF,
    at_stamps,
    base_transforms,
    mount,
    odometry_pose,
    stamp,
    transform_pose,
)

LASER_SCAN = "sensor_msgs/msg/LaserScan"


def _ros2_name(msgtype: str) -> str:
    """'sensor_msgs/LaserScan' -> 'sensor_msgs/msg/LaserScan' (rosbags' spelling)."""
    package, _, name = msgtype.rpartition("/")
    return msgtype if "/msg/" in msgtype else f"{package}/msg/{name}"


def _pick_topic(path: Path, topics: dict[str, str], topic: str | None) -> str:
    """The LaserScan topic to read: ``topic`` (a usage error where the bag has it not), or the
    bag's only one (a data error where it has none)."""
    scans = sorted(t for t, kind in topics.items() if _ros2_name(kind) == LASER_SCAN)
    if topic is not None:
        if topic not in topics:
            raise InvalidArgumentError(
                f"topic: {topic!r} not in {path}; its LaserScan topics: {scans or 'none'}"
            )
        if topic not in scans:
            raise InvalidArgumentError(
                f"topic: {topic!r} of {path} is {topics[topic]}, not {LASER_SCAN}"
            )
        return topic
    if not scans:
        raise FileFormatError(path, "no LaserScan topic")
    if len(scans) > 1:
        raise InvalidArgumentError(f"topic: {path} has LaserScan topics {scans}; pass one")
    return scans[0]


def _odometry_topic(path: Path, topics: dict[str, str], topic: str | None) -> str | None:
    """The nav_msgs/Odometry topic to read: ``topic``, the only one, or ``/odom`` among several
    (None where the bag has none)."""
    found = sorted(t for t, kind in topics.items() if _ros2_name(kind) == ODOMETRY)
    if topic is not None:
        if topic not in found:
            raise InvalidArgumentError(
                f"odometry_topic: {topic!r} not in {path}; its Odometry topics: {found}"
            )
        return topic
    if len(found) > 1 and "/odom" not in found:
        raise InvalidArgumentError(f"odometry_topic: {path} has Odometry topics {found}; pass one")
    return found[0] if len(found) == 1 else ("/odom" if found else None)


@dataclass
class _Messages:
    """What a bag gives a log: the scans, and the odometry and transforms that place them."""

    scans: list[Any] = field(default_factory=list)
    odometry: list[Any] = field(default_factory=list)
    transforms: list[Any] = field(default_factory=list)


def _read_with_rosbags(path: Path, topic: str | None, odometry_topic: str | None) -> _Messages:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        chosen = _pick_topic(path, topics, topic)
        odom = _odometry_topic(path, topics, odometry_topic)
        tf = {t for t, kind in topics.items() if _ros2_name(kind) == TF}
        wanted = [c for c in reader.connections if c.topic in {chosen, odom} | tf]
        out = _Messages()
        for c, _, raw in reader.messages(wanted):  # one message at a time
            kind = out.scans if c.topic == chosen else out.odometry if c.topic == odom else None
            (kind if kind is not None else out.transforms).append(
                reader.deserialize(raw, c.msgtype)
            )
        return out


def _read_records(path: Path, topic: str | None) -> _Messages:
    from rosbags.typesys import Stores, get_typestore

    raw = list(read_raw_messages(path))
    topics = {m.topic: m.msgtype for m in raw}
    chosen = _pick_topic(path, topics, topic)
    store = get_typestore(Stores.ROS1_NOETIC)
    scans = []
    for k, m in enumerate(raw):
        if m.topic == chosen:
            try:
                scans.append(store.deserialize_ros1(m.data, LASER_SCAN))
            except Exception as exc:  # rosbags' SerdeError, struct errors: the message's bytes
                raise FileFormatError(
                    path, f"message {k} on {chosen} is not a LaserScan ({type(exc).__name__})"
                ) from None
    return _Messages(scans)


def _magic(path: Path) -> bytes:
    """The first bytes of a bag file (a ROS 2 bag is a folder: none), without reading it all."""
    if not path.is_file():
        return b""
    with path.open("rb") as f:
        return f.read(9)


def read_bag(
    path: str | Path, topic: str | None = None, odometry_topic: str | None = None
) -> ScanLog:
    """The LaserScan messages of one topic of a bag as a :class:`ScanLog`, with the odometry at
    each scan where the bag has it (``odometry_topic``: a nav_msgs/Odometry topic; default the
    only one, or ``/odom``, else the odom -> base transforms of ``/tf``).

    Scans whose geometry (beam count, angles, range limits) differs from the first are skipped
    and counted in ``skipped``, and so are scans outside the odometry's time span (their
    odometry is NaN).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: bag not found")
    notes: list[str] = []
    is_ros1 = _magic(path) in (b"#ROSBAG V", b"#ROSRECOR")
    try:
        messages = _read_with_rosbags(path, topic, odometry_topic)
        notes.append("read with rosbags")
    except (FileFormatError, InvalidArgumentError):
        raise
    except Exception as exc:
        if not is_ros1:
            raise FileFormatError(
                path, f"rosbags cannot read this bag ({type(exc).__name__}: {exc})"
            ) from None
        why = f"{type(exc).__name__}: {exc}".rstrip(": ")
        notes.append(f"rosbags refused the bag ({why}); read from its chunk records instead")
        messages = _read_records(path, topic)
    if not messages.scans:
        raise FileFormatError(path, "the LaserScan topic has no messages")
    return _with_odometry(_to_log(path, messages.scans, notes), messages)


def _to_log(path: Path, messages: list[Any], notes: list[str]) -> ScanLog:
    first = messages[0]

    def geometry(m: Any) -> tuple[int, float, float, float, float]:
        return (len(m.ranges), m.angle_min, m.angle_increment, m.range_min, m.range_max)

    kept = [m for m in messages if geometry(m) == geometry(first)]
    skipped = Counter({"LaserScan with another geometry": len(messages) - len(kept)})
    # A signalling NaN among the float32 ranges (damaged bytes) raises the invalid flag when
    # widened; it stays a NaN reading, classified invalid like any other.
    with np.errstate(invalid="ignore"):
        ranges = np.stack([np.asarray(m.ranges, dtype=np.float64) for m in kept])
    return as_file_error(
        path,
        lambda: ScanLog(
            ranges=ranges,
            angle_min=float(first.angle_min),
            angle_increment=float(first.angle_increment),
            range_min=float(first.range_min),
            range_max=float(first.range_max),
            stamps=np.array([stamp(m.header) for m in kept]),
            source=str(path),
            skipped={k: v for k, v in skipped.items() if v},
            notes=tuple(notes),
        ),
    )


def _with_odometry(log: ScanLog, messages: _Messages) -> ScanLog:
    """``log`` with the bag's odometry at its stamps (as its poses, of kind ``odometry``) and
    the laser's mounting pose, where the bag has them."""
    if messages.odometry:
        track = np.array([odometry_pose(m) for m in messages.odometry])
        base, source = messages.odometry[0].child_frame_id, "the Odometry topic"
    else:
        found = base_transforms(messages.transforms)
        if not found:
            why = "no odometry in the bag (no Odometry topic, no odom -> base in /tf)"
            return replace(log, notes=(*log.notes, why))
        track = np.array([transform_pose(t) for t in found])
        base, source = found[0].child_frame_id, "/tf (odom -> base)"
    at = at_stamps(track, log.stamps)
    outside = int((~np.isfinite(at).all(axis=1)).sum())
    laser = messages.scans[0].header.frame_id
    mounted = mount(messages.transforms, base, laser)
    found_mount = (
        "the base frame itself"
        if laser.lstrip("/") == base.lstrip("/")
        else "from /tf"
        if mounted is not None
        else "not found, taken as the identity"
    )
    notes = (
        f"odometry from {source}, interpolated at the scans' stamps",
        f"laser frame {laser!r} in {base!r}: {found_mount}",
    )
    skipped = dict(log.skipped)
    if outside:
        skipped["scans outside the odometry's time span"] = outside
    return replace(
        log,
        poses=at,
        pose_kind="odometry",
        odometry_start=np.vstack([np.full((1, 3), np.nan), at[:-1]]),
        odometry_end=at,
        sensor_pose=np.zeros(3) if mounted is None else mounted,
        skipped=skipped,
        notes=(*log.notes, *notes),
    )
