"""Argument checks shared by the public functions: each names the argument at fault."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import InvalidArgumentError, ShapeError

#: dtype kinds that are numbers: bool, integers, floats. Complex (its imaginary part would be
#: dropped), strings (NumPy parses them) and objects are refused.
REAL_KINDS = "biuf"


def as_float_array(name: str, value: npt.ArrayLike) -> np.ndarray:
    """``value`` as a C-contiguous float64 array, or an error naming ``name``."""
    try:
        array = np.asarray(value)
        if array.dtype.kind not in REAL_KINDS:
            raise TypeError(f"dtype {array.dtype}")
        return np.ascontiguousarray(array, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected an array of real numbers ({exc})") from None


def as_poses(name: str, value: npt.ArrayLike, finite: bool = True) -> np.ndarray:
    """An ``(N, 3)`` array of ``[x, y, theta]`` poses (finite unless ``finite=False``); a single
    pose becomes ``(1, 3)``."""
    poses = as_float_array(name, value)
    if poses.ndim == 1 and poses.shape == (3,):
        poses = poses[None, :]
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ShapeError(f"{name}: expected shape (N, 3) of [x, y, theta], got {poses.shape}")
    if finite:
        check_finite(name, poses)
    return poses


def as_pose(name: str, value: npt.ArrayLike) -> np.ndarray:
    """One finite pose ``[x, y, theta]`` of shape ``(3,)``."""
    pose = as_float_array(name, value)
    if pose.shape != (3,):
        raise ShapeError(f"{name}: expected one pose [x, y, theta] of shape (3,), got {pose.shape}")
    check_finite(name, pose)
    return pose


def as_vector(name: str, value: npt.ArrayLike, finite: bool = True) -> np.ndarray:
    """A 1-D float64 array (finite unless ``finite=False``)."""
    vec = as_float_array(name, value)
    if vec.ndim != 1:
        raise ShapeError(f"{name}: expected a 1-D array, got shape {vec.shape}")
    if finite:
        check_finite(name, vec)
    return vec


def check_finite(name: str, array: np.ndarray) -> None:
    """Raises naming the first non-finite entry of ``array``."""
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidArgumentError(
            f"{name}: value {array[index]} at index {index} is not finite; expected finite numbers"
        )


def positive(name: str, value: float) -> float:
    """A positive finite float."""
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InvalidArgumentError(f"{name}: {value}; expected a positive finite number")
    return value


def count(name: str, value: object, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (an integral float such as a yaml's 2000.0 too; 2.7 is not
    truncated but refused)."""
    number = value.item() if isinstance(value, np.generic) else value
    if isinstance(number, float) and number.is_integer():
        number = int(number)
    if isinstance(number, bool) or not isinstance(number, int) or number < minimum:
        raise InvalidArgumentError(f"{name}: {value!r}; expected an integer >= {minimum}")
    return number
