"""Argument checks shared by the public functions: each names the argument at fault."""

from __future__ import annotations

import os
from pathlib import Path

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


def as_floats(name: str, value: npt.ArrayLike) -> np.ndarray:
    """``value`` as float64 of its own shape (a scalar stays 0-d), real numbers only."""
    return as_float_array(name, value).reshape(np.shape(value))


def as_bools(name: str, value: npt.ArrayLike) -> np.ndarray:
    """``value`` as booleans of its own shape: bools, or the integers 0 and 1."""
    array = np.asarray(value)
    if array.dtype.kind == "b":
        return array
    if array.dtype.kind in "iu" and np.isin(array, (0, 1)).all():
        return array.astype(bool)
    raise InvalidArgumentError(f"{name}: expected booleans (or 0 and 1), got dtype {array.dtype}")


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


def same_shape(names: str, *arrays: np.ndarray) -> None:
    """Raises unless the arrays (named together in ``names``) have one shape."""
    if len({a.shape for a in arrays}) > 1:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ShapeError(f"{names}: shapes {shapes}; expected the same")


def broadcast(names: str, *arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays broadcast together (names given together in ``names``), or a ShapeError."""
    try:
        return list(np.broadcast_arrays(*arrays))
    except ValueError:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ShapeError(f"{names}: shapes {shapes} do not broadcast") from None


def check_finite(name: str, array: np.ndarray) -> None:
    """Raises naming the first non-finite entry of ``array``."""
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidArgumentError(
            f"{name}: value {array[index]} at index {index} is not finite; expected finite numbers"
        )


def real(name: str, value: object) -> float:
    """One real number as a float (NaN and inf included: the caller checks the range); None,
    strings, complex numbers and arrays of more than one value are refused."""
    number = value.item() if isinstance(value, np.ndarray) and value.shape == () else value
    if isinstance(number, np.generic) and np.asarray(number).dtype.kind in REAL_KINDS:
        number = number.item()
    if not isinstance(number, int | float):
        raise InvalidArgumentError(f"{name}: {value!r}; expected a real number")
    return float(number)


def positive(name: str, value: float) -> float:
    """A positive finite float."""
    value = real(name, value)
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
    if number > LARGEST_COUNT:
        raise InvalidArgumentError(f"{name}: {value!r}; expected an integer below 2^63")
    return number


#: The largest count the Rust core takes (a u64 / usize; i64 where NumPy indexes with it).
LARGEST_COUNT = 2**63 - 1


def of_type(name: str, value: object, kind: type, what: str, optional: bool = False) -> None:
    """Raises unless ``value`` is a ``kind`` (or None where ``optional``); ``what`` is how the
    message names what was expected ("an OccupancyGrid", "BeamParams or None")."""
    if not (isinstance(value, kind) or (optional and value is None)):
        raise InvalidArgumentError(f"{name}: expected {what}, got {type(value).__name__}")


def choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    """One of the strings ``allowed``."""
    if not isinstance(value, str) or value not in allowed:
        raise InvalidArgumentError(f"{name}: {value!r}; expected one of {allowed}")
    return value


def generator(name: str, rng: object) -> np.random.Generator:
    """``np.random.default_rng(rng)`` (SPEC 7: None, a seed, a SeedSequence or a Generator),
    or an error naming ``name``."""
    try:
        return np.random.default_rng(rng)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(
            f"{name}: {rng!r}; expected None, a seed >= 0 or a numpy Generator ({exc})"
        ) from None


def as_path(name: str, value: object) -> Path:
    """A file path from a string or a path-like object."""
    if not isinstance(value, str | os.PathLike) or value == "":
        raise InvalidArgumentError(f"{name}: {value!r}; expected a file path")
    return Path(value)
