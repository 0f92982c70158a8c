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
    with pytest.raises(sm.InvalidArgumentError, match="topic: '/rear' not in .*LaserScan topics"):
        sm.read_log(path, topic="/rear")


def test_not_a_bag(tmp_path):
    path = tmp_path / "x.bag"
    path.write_bytes(b"hello world, not a bag")
    with pytest.raises(sm.FileFormatError, match="x.bag"):
        sm.read_log(path)


@pytest.mark.parametrize("seed", range(12))
def test_a_damaged_ros1_bag_is_the_projects_error_or_reads(tmp_path, seed):
    # Bytes changed and the file cut short at random (seeded): struct.error, KeyError,
    # UnicodeDecodeError and rosbags' own errors used to reach the caller.
    rng = np.random.default_rng(seed)
    data = bytearray((DATA / "bags" / "laser_scan_sparsifier_demo.bag").read_bytes())
    at = rng.integers(0, 4096, size=8)  # the bag header, the first chunk's records
    data_view = np.frombuffer(data, dtype=np.uint8).copy()
    data_view[at] = rng.integers(0, 256, size=at.size)
    cut = data_view[: int(rng.integers(13, data_view.size))] if seed % 2 else data_view
    path = tmp_path / "damaged.bag"
    path.write_bytes(cut.tobytes())
    try:
        sm.read_log(path)
    except sm.SensorModelsError as exc:
        assert "damaged.bag" in str(exc)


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


def _quaternion(store, yaw):
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    return Quaternion(x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2)))


def _odometry(store, sec, nanosec, x, y, yaw):
    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="odom"
    )
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=_quaternion(store, yaw)
    )
    return t["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=np.zeros(36),
        ),
    )


def _transform(store, sec, nanosec, parent, child, x, y, yaw):
    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=parent
    )
    transform = t["geometry_msgs/msg/Transform"](
        translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
        rotation=_quaternion(store, yaw),
    )
    stamped = t["geometry_msgs/msg/TransformStamped"](
        header=header, child_frame_id=child, transform=transform
    )
    return t["tf2_msgs/msg/TFMessage"](transforms=[stamped])


def _nav2_bag(path, odometry_topic=True):
    """Four scans at 10.0-10.3 s in frame "laser", the odometry at 9.95 + 0.1 k s driving
    x = 0.5 t', yaw = 0.2 t' (t' = stamp - 9.95), on /odom or as odom -> base_link on /tf, and
    the laser 0.2 m ahead of the base turned by 0.1 rad on /tf_static."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(path, version=8) as writer:
        kinds = {
            "/scan": "sensor_msgs/msg/LaserScan",
            "/odom": "nav_msgs/msg/Odometry",
            "/tf": "tf2_msgs/msg/TFMessage",
            "/tf_static": "tf2_msgs/msg/TFMessage",
        }
        conn = {k: writer.add_connection(k, v, typestore=store) for k, v in kinds.items()}

        def write(topic, message, ns):
            writer.write(conn[topic], ns, store.serialize_cdr(message, kinds[topic]))

        mount = _transform(store, 9, 0, "base_link", "laser", 0.2, 0.0, 0.1)
        write("/tf_static", mount, 9_000_000_000)
        for k in range(6):
            sec, nanosec = divmod(9_950_000_000 + k * 100_000_000, 1_000_000_000)
            x, yaw = 0.5 * 0.1 * k, 0.2 * 0.1 * k
            if odometry_topic:
                write("/odom", _odometry(store, sec, nanosec, x, 0.0, yaw), sec * 10**9 + nanosec)
            else:
                message = _transform(store, sec, nanosec, "odom", "base_link", x, 0.0, yaw)
                write("/tf", message, sec * 10**9 + nanosec)
        for i, msg in enumerate(_scans(store, 4)):
            write("/scan", msg, 10_000_000_000 + i * 100_000_000)
    return path


@pytest.mark.parametrize("odometry_topic", [True, False])
def test_bag_odometry_and_mount(tmp_path, odometry_topic):
    log = sm.read_log(_nav2_bag(tmp_path / "nav2bag", odometry_topic))
    # The odometry at each scan's stamp, linearly between the messages around it.
    t = log.stamps - 9.95
    np.testing.assert_allclose(log.odometry_end, np.column_stack([0.5 * t, 0 * t, 0.2 * t]))
    assert np.isnan(log.odometry_start[0]).all()
    np.testing.assert_allclose(log.odometry_start[1:], log.odometry_end[:-1])
    assert log.pose_kind == "odometry"
    np.testing.assert_allclose(log.sensor_pose, [0.2, 0.0, 0.1], atol=1e-12)
    source = "the Odometry topic" if odometry_topic else "/tf (odom -> base)"
    assert any(source in n for n in log.notes)
    # A wrong topic names the bag's LaserScan topics.
    with pytest.raises(sm.InvalidArgumentError, match=r"LaserScan topics: \['/scan'\]"):
        sm.read_log(tmp_path / "nav2bag", topic="/scan_front")


def test_bag_without_odometry_says_so(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "scans_only"
    with Writer(path, version=8) as writer:
        conn = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for i, msg in enumerate(_scans(store, 3)):
            writer.write(conn, 1 + i, store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    log = sm.read_log(path)
    assert log.odometry_end is None and log.poses is None
    assert any("no odometry in the bag" in n for n in log.notes)
    with pytest.raises(sm.InvalidArgumentError, match="odometry-topic: .* CARMEN"):
        sm.read_log(DATA / "carmen" / "intel-corrected.log.gz", odometry_topic="/odom")


def test_the_intel_benchmark_bag_reads_as_a_nav2_user_has_it():
    import tarfile

    from conftest import shared

    archive = shared("bags", "intel-odom-original.bag.tar.xz")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        (bag,) = __import__("pathlib").Path(tmp).glob("*.bag")
        log = sm.read_log(bag)
    assert (len(log), log.beams, log.range_max) == (13631, 180, 20.0)
    assert log.pose_kind == "odometry" and not log.sensor_pose.any()
    # The last scan comes after the last odometry message: counted, not dropped.
    assert log.skipped == {"scans outside the odometry's time span": 1}
    steps = np.hypot(*np.diff(log.odometry_end[:-1, :2], axis=0).T)
    # About 5 cm of odometry a scan.
    assert np.isnan(log.odometry_end[-1]).all() and 0.02 < np.median(steps) < 0.1


@pytest.mark.parametrize(
    ("field", "value"), [("angle_min", float("nan")), ("angle_increment", 7.0), ("range_min", -1.0)]
)
def test_a_bag_whose_scans_have_no_geometry_is_a_file_error(tmp_path, field, value):
    # Found by fuzzing: such a bag's log was refused as an argument error, not naming the file.
    from dataclasses import replace

    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "odd.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for i, msg in enumerate(_scans(store, 3)):
            odd = replace(msg, **{field: value})
            writer.write(conn, 10**9 + i, store.serialize_ros1(odd, "sensor_msgs/msg/LaserScan"))
    with pytest.raises(sm.FileFormatError, match=f"odd.bag: .*{field}"):
        sm.read_log(path)
