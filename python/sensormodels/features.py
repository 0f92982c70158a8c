"""Features of a laser scan ([PR] 6.6; the lecture's "Features (sonar, laser, vision): extract
features such as doors, hallways from sensor data"), extracted in the Rust core:

- line segments by split-and-merge, each fitted by total least squares in normal form
  x cos(alpha) + y sin(alpha) = rho (rho >= 0) with the covariance of (rho, alpha);
- corners, where two lines adjacent in the scan meet within ``corner_angle``;
- doors and hallway openings, gaps of ``door_width`` between collinear segments through which
  every beam reads beyond the line.

Everything is in the sensor's frame. :meth:`ScanFeatures.landmarks` gives the corners and doors
as landmark measurements (range, bearing, signature = :data:`CORNER` or :data:`DOOR`) for the
landmark model and its data association; lines are kept in their normal form.
A full-circle scan is not joined across its first and last beam.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from . import _core
from ._validation import as_float_array, count, of_type, real
from .errors import InvalidArgumentError
from .scan import LaserScan

Array = npt.NDArray[np.float64]

#: The signatures of features as landmarks.
CORNER, DOOR = 1.0, 2.0
#: The columns of :attr:`ScanFeatures.lines`.
LINE_COLUMNS = (
    "rho",
    "alpha",
    "var_rho",
    "var_alpha",
    "cov_rho_alpha",
    "x0",
    "y0",
    "x1",
    "y1",
    "first_beam",
    "last_beam",
    "points",
    "rms",
)


@dataclass(frozen=True)
class FeatureParams:
    """The extraction's parameters (m, rad), checked by the core: points are readings in
    [min_range, max_range) (and the scan's own limits); clusters break where neighbours are more
    than ``break_distance + break_ratio * range`` apart; a segment splits where a point is more
    than ``split_distance`` off its chord; a line needs ``min_points`` points and
    ``min_length``; corners meet at an angle in ``corner_angle`` within ``corner_gap`` of the
    lines' ends; doors are gaps of ``door_width`` between segments whose normals differ by at
    most ``door_alignment`` and offsets by at most ``door_offset``. The fields' order is the
    order the core reads them in."""

    min_range: float = 0.0
    max_range: float = np.inf
    break_distance: float = 0.2
    break_ratio: float = 0.05
    split_distance: float = 0.05
    min_points: int = 5
    min_length: float = 0.3
    corner_angle: tuple[float, float] = (np.radians(60.0), np.radians(120.0))
    corner_gap: float = 0.3
    door_width: tuple[float, float] = (0.7, 1.2)
    door_alignment: float = np.radians(5.0)
    door_offset: float = 0.1

    def __post_init__(self) -> None:
        # The types here; the ranges by the core (one place for them), here too so that a bad
        # value is refused when the object is made, not at its first use.
        for name, value in asdict(self).items():
            if name == "min_points":
                checked: object = count(name, value)
            elif isinstance(value, tuple):
                pair = as_float_array(name, value)
                if pair.shape != (2,):
                    raise InvalidArgumentError(f"{name}: {value!r}; expected (low, high)")
                checked = (float(pair[0]), float(pair[1]))
            else:
                checked = real(name, value)
            object.__setattr__(self, name, checked)
        _core.scan_features(np.zeros(0), np.zeros(0), tuple(asdict(self).values()))


@dataclass(frozen=True)
class ScanFeatures:
    """``lines`` ``(K, 13)`` (columns :data:`LINE_COLUMNS`), ``corners`` ``(C, 5)`` (x, y,
    angle between the lines folded to [0, pi/2], the two lines' rows), ``doors`` ``(D, 5)``
    (x, y of the gap's middle, width, the two lines' rows), and ``points``: how many beams were
    points (fewer than two: no features)."""

    lines: Array
    corners: Array
    doors: Array
    points: int

    def counts(self) -> dict[str, int]:
        return {"lines": len(self.lines), "corners": len(self.corners), "doors": len(self.doors)}

    def landmarks(self) -> Array:
        """Corners and doors as landmark features ``(M, 4)``: range, bearing, signature
        (:data:`CORNER`, :data:`DOOR`) and a NaN landmark row (the correspondence unknown)."""
        xy = np.vstack([self.corners[:, :2], self.doors[:, :2]])
        sig = np.concatenate([np.full(len(self.corners), CORNER), np.full(len(self.doors), DOOR)])
        return np.column_stack(
            [
                np.hypot(xy[:, 0], xy[:, 1]),
                np.arctan2(xy[:, 1], xy[:, 0]),
                sig,
                np.full(len(sig), np.nan),
            ]
        )


def extract_features(scan: LaserScan, params: FeatureParams | None = None) -> ScanFeatures:
    """The lines, corners and doors of ``scan`` (see the module notes)."""
    of_type("scan", scan, LaserScan, "a LaserScan")
    of_type("params", params, FeatureParams, "FeatureParams or None", optional=True)
    p = params or FeatureParams()
    limits = asdict(p)
    limits["min_range"] = max(p.min_range, scan.range_min)
    limits["max_range"] = min(p.max_range, scan.range_max)
    out = _core.scan_features(
        np.ascontiguousarray(scan.ranges, dtype=float),
        np.ascontiguousarray(scan.angles, dtype=float),
        tuple(limits.values()),
    )
    return ScanFeatures(out["lines"], out["corners"], out["doors"], int(out["points"]))
