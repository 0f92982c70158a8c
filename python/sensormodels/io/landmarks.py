"""Readers of real landmark logs (``../shared/data/SOURCES.md`` says what each holds):

- :func:`read_plaza`: CMU Plaza (Djugash et al.), UWB range-only beacons: the MATLAB file's
  ``TL`` (beacon id, x, y), ``TD`` (t, sender, beacon, range m), ``DR`` (t, distance travelled,
  heading change: the dead reckoning's increments) and ``GT`` (t, x, y, heading);
- :func:`read_mrclam`: UTIAS MRCLAM (Leung et al. 2011), range and bearing to barcoded
  landmarks: ``Barcodes.dat`` (subject, barcode), ``Landmark_Groundtruth.dat`` (subject, x, y,
  sd x, sd y), ``RobotN_Measurement.dat`` (t, barcode, range, bearing: the second column is the
  barcode although the header says subject) and ``RobotN_Odometry.dat`` (t, v, w).

Both give a :class:`LandmarkLog`: features as the landmark model scores them (range, bearing,
signature, landmark row) and the odometry as motions (dx, dy, dtheta) in the robot frame, the
odometry motion model's input. What a reader leaves out is counted in ``notes``; a malformed
line is an error naming the file and line.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import FileFormatError
from ..models.landmark import LandmarkMap
from .text_table import read_numbers

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LandmarkLog:
    """Features and odometry of one robot.

    ``times`` ``(K,)`` sorted and ``features`` ``(K, 4)``: range, bearing, signature (NaN where
    not measured) and the landmark's row in ``landmarks``; ``motion_times`` ``(T,)``: the end of
    each odometry increment ``motions`` ``(T, 3)`` (dx, dy, dtheta in the frame of its start),
    the first starting at ``start_time``; ``ground_truth`` ``(G, 4)`` (t, x, y, theta) or None;
    ``kind`` the landmark model's (``"range"``, ``"range-bearing"``); ``notes``: counts of what
    the reader left out or changed, by reason."""

    landmarks: LandmarkMap
    times: Array
    features: Array
    motion_times: Array
    motions: Array
    start_time: float
    kind: str
    ground_truth: Array | None = None
    notes: dict[str, int] = field(default_factory=dict)

    def dead_reckoning(self, start: npt.ArrayLike) -> Array:
        """The poses ``(T + 1, 3)`` at ``start_time`` and each motion's end, the motions
        chained from ``start`` (x, y, theta)."""
        p0 = np.asarray(start, dtype=float)
        theta = p0[2] + np.concatenate([[0.0], np.cumsum(self.motions[:, 2])])
        c, s = np.cos(theta[:-1]), np.sin(theta[:-1])
        dx, dy = self.motions[:, 0], self.motions[:, 1]
        x = p0[0] + np.concatenate([[0.0], np.cumsum(c * dx - s * dy)])
        y = p0[1] + np.concatenate([[0.0], np.cumsum(s * dx + c * dy)])
        return np.column_stack([x, y, theta])

    def epochs(self) -> list[npt.NDArray[np.int64]]:
        """The indices of the features taken at one time (one image, one ranging round), for
        each time with two or more."""
        starts = np.flatnonzero(np.diff(self.times, prepend=np.nan, append=np.nan) != 0)
        return [np.arange(a, b) for a, b in itertools.pairwise(starts) if b - a >= 2]


def _plaza_file(path: Path) -> Path:
    if path.is_dir():
        found = sorted(path.glob("*.mat"))
        if len(found) != 1:
            raise FileFormatError(path, f"expected one Plaza .mat file, found {len(found)}")
        return found[0]
    return path


def read_plaza(path: str | Path) -> LandmarkLog:
    """The CMU Plaza log of a ``.mat`` file (or a directory holding one). The ranges are
    sorted by time (the file holds two runs of them out of order: counted as "reordered");
    a range to a beacon the file does not survey, or not finite, is left out and counted.
    Each dead-reckoning increment turns, then travels (the order that fits the ground truth
    best: 1.90 m RMS over Plaza1's 1.86 km against 1.97 m travelling first)."""
    from scipy.io import loadmat

    file = _plaza_file(Path(path))
    try:
        mat = loadmat(file)
    except (OSError, ValueError, NotImplementedError) as exc:
        raise FileFormatError(file, f"not a readable MATLAB file ({exc})") from None
    tables = {}
    for key, width in (("TL", 3), ("TD", 4), ("DR", 3), ("GT", 4)):
        value = mat.get(key)
        if not isinstance(value, np.ndarray) or value.ndim != 2 or value.shape[1] != width:
            raise FileFormatError(file, f"expected a table {key} of {width} columns")
        tables[key] = np.asarray(value, dtype=float)
    landmarks = LandmarkMap.from_arrays(tables["TL"][:, 1:], ids=tables["TL"][:, 0].astype(int))
    ranges, notes = _plaza_ranges(tables["TD"], landmarks)
    dr, gt = tables["DR"], tables["GT"]
    motions = np.column_stack([dr[:, 1] * np.cos(dr[:, 2]), dr[:, 1] * np.sin(dr[:, 2]), dr[:, 2]])
    features = np.column_stack(
        [ranges[:, 1], np.full((len(ranges), 2), np.nan), landmarks.rows(ranges[:, 0])]
    )
    start = float(gt[0, 0])
    return LandmarkLog(
        landmarks, ranges[:, 2], features, dr[:, 0], motions, start, "range", gt, notes
    )


def _plaza_ranges(td: Array, landmarks: LandmarkMap) -> tuple[Array, dict[str, int]]:
    """(beacon id, range, t) rows of the usable ranges, sorted by time, and the counts left out."""
    known = np.isin(td[:, 2], landmarks.ids)
    finite = np.isfinite(td).all(axis=1)
    keep = known & finite & (td[:, 3] > 0)
    notes = {
        "unknown beacon": int((finite & ~known).sum()),
        "not a positive finite range": int((~finite | (td[:, 3] <= 0)).sum()),
        "reordered": int((np.diff(td[:, 0]) < 0).sum()),
    }
    rows = td[keep]
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    return np.column_stack([rows[:, 2], rows[:, 3], rows[:, 0]]), notes


def read_mrclam(path: str | Path, robot: int = 1) -> LandmarkLog:
    """Robot ``robot``'s log of a UTIAS MRCLAM dataset directory. Barcodes become the
    landmarks' rows (subjects 6 and up: landmarks; 1-5 are the robots, whose sightings are
    left out and counted as "other robots"); the odometry's (v, w) are held from one row to
    the next and integrated exactly (arcs). No robot ground truth is read."""
    root = Path(path)
    codes = read_numbers(root / "Barcodes.dat", 2).astype(int)
    truth = read_numbers(root / "Landmark_Groundtruth.dat", 5)
    meas = read_numbers(root / f"Robot{robot}_Measurement.dat", 4)
    odo = read_numbers(root / f"Robot{robot}_Odometry.dat", 3)
    subject_of = {int(b): int(s) for s, b in codes}
    landmarks = LandmarkMap.from_arrays(truth[:, 1:3], ids=truth[:, 0].astype(int))
    subjects = np.array([subject_of.get(int(b), -1) for b in meas[:, 1]], dtype=int)
    is_landmark = np.isin(subjects, landmarks.ids)
    notes = {
        "other robots": int(np.isin(subjects, np.arange(1, 6)).sum()),
        "unknown barcode": int((subjects < 0).sum()),
    }
    notes["unsurveyed subject"] = int(len(meas) - is_landmark.sum() - sum(notes.values()))
    keep = np.flatnonzero(is_landmark)
    keep = keep[np.argsort(meas[keep, 0], kind="stable")]
    sig = np.full(len(keep), np.nan)
    features = np.column_stack([meas[keep, 2], meas[keep, 3], sig, landmarks.rows(subjects[keep])])
    times, motions = _arcs(odo)
    return LandmarkLog(
        landmarks,
        meas[keep, 0],
        features,
        times,
        motions,
        float(odo[0, 0]),
        "range-bearing",
        None,
        notes,
    )


def _arcs(odo: Array) -> tuple[Array, Array]:
    """Motions of (t, v, w) rows, each held until the next row's time: the arc's chord in the
    frame of its start."""
    dt = np.diff(odo[:, 0])
    v, w = odo[:-1, 1], odo[:-1, 2]
    dtheta = w * dt
    straight = np.abs(dtheta) < 1e-9
    safe = np.where(straight, 1.0, w)
    dx = np.where(straight, v * dt, v / safe * np.sin(dtheta))
    dy = np.where(straight, 0.5 * v * dt * dtheta, v / safe * (1 - np.cos(dtheta)))
    return odo[1:, 0], np.column_stack([dx, dy, dtheta])
