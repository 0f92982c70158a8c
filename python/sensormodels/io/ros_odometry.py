"""Odometry from ROS messages: nav_msgs/Odometry or the odom -> base transforms of ``/tf``, as a
track of stamped poses, and that track at other stamps (a scan's); the laser's mounting pose from
``/tf`` or ``/tf_static``. Shared by the laser and sonar bag readers."""

from __future__ import annotations

from typing import Any

import numpy as np

ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
#: The child frames a robot's base goes by in REP-105 setups.
BASE_FRAMES = ("base_link", "base_footprint", "base")


def stamp(header: Any) -> float:
    """A std_msgs/Header's stamp in seconds."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def yaw(q: Any) -> float:
    """The heading of a geometry_msgs/Quaternion."""
    return float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))


def odometry_pose(message: Any) -> tuple[float, float, float, float]:
    """(stamp, x, y, yaw) of a nav_msgs/Odometry."""
    p = message.pose.pose
    return stamp(message.header), p.position.x, p.position.y, yaw(p.orientation)


def transform_pose(t: Any) -> tuple[float, float, float, float]:
    """(stamp, x, y, yaw) of a geometry_msgs/TransformStamped."""
    v = t.transform.translation
    return stamp(t.header), v.x, v.y, yaw(t.transform.rotation)


def base_transforms(messages: list[Any], odom_frame: str = "odom") -> list[Any]:
    """The odom -> base transforms of TFMessages (the first base frame of :data:`BASE_FRAMES`
    that the odometry frame has as a child)."""
    found = [
        t
        for m in messages
        for t in m.transforms
        if t.header.frame_id.lstrip("/") == odom_frame
        and t.child_frame_id.lstrip("/") in BASE_FRAMES
    ]
    if not found:
        return []
    base = found[0].child_frame_id
    return [t for t in found if t.child_frame_id == base]


def mount(messages: list[Any], base: str, laser: str) -> np.ndarray | None:
    """The laser frame's pose in the base frame (x, y, yaw) from TFMessages, where one transform
    joins them directly (None where none does); the laser frame being the base is the identity."""
    if laser.lstrip("/") == base.lstrip("/"):
        return np.zeros(3)
    for m in messages:
        for t in m.transforms:
            if (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/")) == (
                base.lstrip("/"),
                laser.lstrip("/"),
            ):
                return np.array(transform_pose(t)[1:])
    return None


def at_stamps(track: np.ndarray, stamps: np.ndarray) -> np.ndarray:
    """The (T, 4) track of (stamp, x, y, yaw) interpolated linearly at ``stamps`` (headings
    unwrapped first); NaN outside the track's time span."""
    order = np.argsort(track[:, 0], kind="stable")
    t, x, y = track[order, 0], track[order, 1], track[order, 2]
    heading = np.unwrap(track[order, 3])
    out = np.column_stack(
        [np.interp(stamps, t, x), np.interp(stamps, t, y), np.interp(stamps, t, heading)]
    )
    out[(stamps < t[0]) | (stamps > t[-1])] = np.nan
    out[:, 2] = np.arctan2(np.sin(out[:, 2]), np.cos(out[:, 2]))
    return out
