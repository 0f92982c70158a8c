"""Planar poses and the end points of range-finder beams.

Poses are ``(N, 3)`` float64 arrays ``[x, y, theta]`` (metres, radians), frames per ROS REP-103:
x forward, y left, theta counter-clockwise. The pose functions broadcast: either argument may be
one pose ``(3,)`` or ``N`` poses ``(N, 3)``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_float_array, as_floats, as_pose, as_poses, as_vector, check_finite
from .errors import InvalidArgumentError, ShapeError


def wrap_angle(angle: npt.ArrayLike) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    a = as_floats("angle", angle)
    with np.errstate(invalid="ignore"):  # inf wraps to NaN: no angle
        return np.asarray((a + np.pi) % (2 * np.pi) - np.pi)


def _pose_array(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = as_float_array(name, value)
    if array.shape[-1:] != (3,) or array.ndim > 2:
        raise ShapeError(
            f"{name}: expected shape (3,) or (N, 3) of [x, y, theta], got {array.shape}"
        )
    check_finite(name, array)
    return array


def compose(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """``a ∘ b``: pose ``b`` given in frame ``a``, expressed in ``a``'s parent frame."""
    a, b = _pose_array("a", a), _pose_array("b", b)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def inverse(p: npt.ArrayLike) -> np.ndarray:
    """The inverse transform: ``compose(inverse(p), p)`` is the identity."""
    p = _pose_array("p", p)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = -c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, wrap_angle(-p[..., 2])], axis=-1)


def relative(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """The pose of ``b`` in the frame of ``a``: ``compose(inverse(a), b)``."""
    return compose(inverse(a), b)


def end_points(
    ranges: npt.ArrayLike,
    angles: npt.ArrayLike,
    poses: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    frame: str = "world",
) -> np.ndarray:
    """End points of K beams seen from N robot poses, computed in the Rust core.

    Parameters
    ----------
    ranges : (K,) or (N, K) array, metres
        One scan seen from every pose (the particle-filter case) or one scan per pose (a log).
        Non-finite readings (REP-117: NaN invalid, +inf no return, -inf too close) give NaN.
    angles : (K,) array, radians
        Beam bearings in the sensor frame (``LaserScan.angles``).
    poses : (N, 3) or (3,) array
        Robot poses ``[x, y, theta]`` in the world frame.
    sensor_pose : (3,) array
        The sensor's mounting pose on the robot, composed before the beam.
    frame : {"world", "robot", "sensor"}
        Frame of the returned points.

    Returns
    -------
    (N, K, 2) array of end points, metres.

    Notes
    -----
    With the sensor at world pose ``(x, y, theta) = pose ∘ sensor_pose``, the beam of range ``d``
    at bearing ``a`` ends at ``(x + d cos(theta + a), y + d sin(theta + a))``. The lecture's slide
    "Handling Range Measurement on Grid" writes the rotation as ``[[cos, sin], [-sin, cos]]``,
    which for a counter-clockwise theta is the transpose of the rotation; this function uses the
    rotation ``[[cos, -sin], [sin, cos]]``.
    """
    poses = as_poses("poses", poses)
    angles = as_vector("angles", angles)
    r = as_float_array("ranges", ranges)
    n, k = poses.shape[0], angles.shape[0]
    if r.shape not in ((k,), (n, k)):
        raise ShapeError(
            f"ranges: expected shape ({k},) or ({n}, {k}) for {k} angles and {n} poses, "
            f"got {r.shape}"
        )
    if frame not in ("world", "robot", "sensor"):
        raise InvalidArgumentError(f"frame: {frame!r}; expected 'world', 'robot' or 'sensor'")
    mount = as_pose("sensor_pose", sensor_pose)
    return _core.end_points(poses, tuple(mount), angles, r, frame)
