"""sensor_msgs/LaserScan topics of ROS1 and ROS2 bags, through ``rosbags``.

ROS2 bags (a directory with ``metadata.yaml``) and standard ROS1 2.0 bags are read by
``rosbags``' ``AnyReader``. A ROS1 bag that ``rosbags`` refuses (a non-standard index, or the
pre-2.0 ``#ROSRECORD V1.2`` format) is read record by record from its chunks
(:mod:`sensormodels.io.ros1_records`), and the log's ``notes`` say so and why. Messages are
deserialised by ``rosbags`` either way.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError
from ..scan import ScanLog
from .ros1_records import read_raw_messages

LASER_SCAN = "sensor_msgs/msg/LaserScan"


def _ros2_name(msgtype: str) -> str:
    """'sensor_msgs/LaserScan' -> 'sensor_msgs/msg/LaserScan' (rosbags' spelling)."""
    package, _, name = msgtype.rpartition("/")
    return msgtype if "/msg/" in msgtype else f"{package}/msg/{name}"


def _pick_topic(path: Path, topics: dict[str, str], topic: str | None) -> str:
    scans = sorted(t for t, kind in topics.items() if _ros2_name(kind) == LASER_SCAN)
    if topic is not None:
        if topic not in topics:
            raise FileFormatError(path, f"topic {topic!r} not in the bag; it has {sorted(topics)}")
        if topic not in scans:
            raise FileFormatError(path, f"topic {topic!r} is {topics[topic]}, not {LASER_SCAN}")
        return topic
    if len(scans) != 1:
        raise FileFormatError(
            path, f"expected one LaserScan topic, found {scans or 'none'}; pass topic="
        )
    return scans[0]


def _read_with_rosbags(path: Path, topic: str | None) -> list[Any]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        chosen = _pick_topic(path, topics, topic)
        connections = [c for c in reader.connections if c.topic == chosen]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections)]


def _read_records(path: Path, topic: str | None) -> list[Any]:
    from rosbags.typesys import Stores, get_typestore

    raw = list(read_raw_messages(path))
    topics = {m.topic: m.msgtype for m in raw}
    chosen = _pick_topic(path, topics, topic)
    store = get_typestore(Stores.ROS1_NOETIC)
    return [store.deserialize_ros1(m.data, LASER_SCAN) for m in raw if m.topic == chosen]


def read_bag(path: str | Path, topic: str | None = None) -> ScanLog:
    """The LaserScan messages of one topic of a bag as a :class:`ScanLog` (no poses).

    Scans whose geometry (beam count, angles, range limits) differs from the first are skipped
    and counted in ``skipped``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: bag not found")
    notes: list[str] = []
    is_ros1 = path.is_file() and path.read_bytes()[:9] in (b"#ROSBAG V", b"#ROSRECOR")
    try:
        messages = _read_with_rosbags(path, topic)
        notes.append("read with rosbags")
    except FileFormatError:
        raise
    except Exception as exc:
        if not is_ros1:
            raise FileFormatError(
                path, f"rosbags cannot read this bag ({type(exc).__name__}: {exc})"
            ) from None
        why = f"{type(exc).__name__}: {exc}".rstrip(": ")
        notes.append(f"rosbags refused the bag ({why}); read from its chunk records instead")
        messages = _read_records(path, topic)
    if not messages:
        raise FileFormatError(path, "the LaserScan topic has no messages")
    return _to_log(path, messages, notes)


def _to_log(path: Path, messages: Iterable[Any], notes: list[str]) -> ScanLog:
    messages = list(messages)
    first = messages[0]

    def geometry(m: Any) -> tuple[int, float, float, float, float]:
        return (len(m.ranges), m.angle_min, m.angle_increment, m.range_min, m.range_max)

    kept = [m for m in messages if geometry(m) == geometry(first)]
    skipped = Counter({"LaserScan with another geometry": len(messages) - len(kept)})
    return ScanLog(
        ranges=np.stack([np.asarray(m.ranges, dtype=np.float64) for m in kept]),
        angle_min=float(first.angle_min),
        angle_increment=float(first.angle_increment),
        range_min=float(first.range_min),
        range_max=float(first.range_max),
        stamps=np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in kept]),
        source=str(path),
        skipped={k: v for k, v in skipped.items() if v},
        notes=tuple(notes),
    )
