"""ROS bags: the two real ROS1 bags, and a ROS2 bag written here with rosbags."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA
from sensormodels.io.ros1_records import read_raw_messages


def test_ros1_bag_with_non_standard_index():
    log = sm.read_log(DATA / "bags" / "laser_scan_matcher_demo.bag")
    assert (len(log), log.beams) == (360, 681)
    assert log.angle_min == pytest.approx(-2.086, abs=1e-3)
    assert log.angles[-1] == pytest.approx(2.086, abs=1e-3)
    assert (log.range_min, log.range_max) == pytest.approx((0.02, 5.6))
    assert any("chunk records" in note for note in log.notes)
    assert log.poses is None and log.pose_kind is None
    # 0.0 marks invalid beams in this bag: classified invalid (below range_min), not dropped.
    zeros = log.ranges == 0.0
    assert zeros.any() and (log.classify()[zeros] == sm.BeamClass.INVALID).all()
    assert 35 < log.stamps[-1] - log.stamps[0] < 37


def test_rosbags_itself_refuses_that_bag():
    from rosbags.rosbag1 import Reader

    with pytest.raises(Exception), Reader(DATA / "bags" / "laser_scan_matcher_demo.bag") as r:  # noqa: B017
        list(r.messages())


def test_rosrecord_v12_bag():
    log = sm.read_log(DATA / "bags" / "laser_scan_sparsifier_demo.bag")
    assert (len(log), log.beams) == (123, 512)
    assert log.angle_min == pytest.approx(-np.pi / 2, abs=1e-6)
    assert np.all(np.diff(log.stamps) >= 0)


def test_raw_records_agree_with_rosbags_on_a_standard_bag(tmp_path):
    """Write a standard ROS1 bag with rosbags; both readers see the same messages."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    scans = _scans(store, 5)
    path = tmp_path / "std.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for i, msg in enumerate(scans):
            writer.write(
                conn, 1_000_000_000 + i, store.serialize_ros1(msg, "sensor_msgs/msg/LaserScan")
            )
    log = sm.read_log(path)
    assert "read with rosbags" in log.notes
    raw = list(read_raw_messages(path))
    assert [m.time_ns for m in raw] == [1_000_000_000 + i for i in range(5)]
    np.testing.assert_array_equal(log.ranges, np.stack([s.ranges for s in scans]).astype(float))


def test_ros2_bag(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    scans = _scans(store, 4)
    path = tmp_path / "ros2bag"
    with Writer(path, version=8) as writer:
        conn = writer.add_connection("/front/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for i, msg in enumerate(scans):
            writer.write(
                conn, 2_000_000_000 + i, store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan")
            )
    log = sm.read_log(path)
    assert (len(log), log.beams) == (4, 7)
    np.testing.assert_allclose(log.ranges[2], scans[2].ranges)
    np.testing.assert_allclose(log.stamps, [10.0, 10.1, 10.2, 10.3])
    with pytest.raises(sm.FileFormatError, match="topic '/rear' not in the bag"):
        sm.read_log(path, topic="/rear")


def test_not_a_bag(tmp_path):
    path = tmp_path / "x.bag"
    path.write_bytes(b"hello world, not a bag")
    with pytest.raises(sm.FileFormatError, match="x.bag"):
        sm.read_log(path)


def _scans(store, n):
    LaserScan = store.types["sensor_msgs/msg/LaserScan"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    fields = LaserScan.__dataclass_fields__
    out = []
    for i in range(n):
        header_kwargs = {"stamp": Time(sec=10, nanosec=i * 100_000_000), "frame_id": "laser"}
        if "seq" in Header.__dataclass_fields__:
            header_kwargs["seq"] = i
        ranges = np.linspace(1.0, 2.0, 7, dtype=np.float32) + i
        kwargs = {
            "header": Header(**header_kwargs),
            "angle_min": -0.3,
            "angle_max": 0.3,
            "angle_increment": 0.1,
            "time_increment": 0.0,
            "scan_time": 0.1,
            "range_min": 0.1,
            "range_max": 10.0,
            "ranges": ranges,
            "intensities": np.zeros(0, dtype=np.float32),
        }
        out.append(LaserScan(**{k: v for k, v in kwargs.items() if k in fields}))
    return out
