"""The SLAM benchmark's metric (Kümmerle et al. 2009, "On measuring the accuracy of SLAM
algorithms"): a trajectory scored by the manually verified relations between its scans.

A relations file has one relation a line, ``t1 t2 x y z roll pitch yaw``: the pose of the
scan stamped t2 in the frame of the scan stamped t1 (stamps are the raw log's FLASER
ipc_timestamps). For a trajectory x, the error of relation (i, j, d) is ``d (-) (x_i^-1 (+)
x_j)``; its translation and rotation are reported over all relations (mean, std, median, p95,
max), and Kümmerle's squared form (the mean of the squared errors) beside them.

The relations have errors of their own: where three of them close a triangle (i to j, j to k
and i to k), the composition of the first two should equal the third, and its closure error
(:func:`closure_errors`) holds all three's. With independent isotropic errors of one standard
deviation s per axis, a closure's translation has 3 s^2 a axis, so one relation's median
translation error is about the closures' median over sqrt(3) (:func:`own_error`): a floor no
trajectory's relation error can be measured below.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError, InvalidArgumentError
from ..geometry import compose, relative, wrap_angle
from ..scan import ScanLog

#: How close (s) a relation's stamp must be to a scan's to key it (the files' stamps equal
#: the raw logs' to 1e-3 s).
STAMP_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Relations:
    """The relations of a file: the stamps (N,) of their two scans and the motion (N, 3), the
    second scan's pose (x, y, yaw) in the first's frame."""

    t1: np.ndarray
    t2: np.ndarray
    motion: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return len(self.t1)


def read_relations(path: str | Path) -> Relations:
    """The relations of ``path``; a line that is not eight numbers is an error naming it."""
    file = Path(path)
    if not file.is_file():
        raise InvalidArgumentError(f"relations: {path}: not a file")
    rows = []
    for number, line in enumerate(file.read_text(errors="replace").splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            values = []
        if len(values) != 8 or not np.isfinite(values).all():
            expected = "expected eight numbers: t1 t2 x y z roll pitch yaw"
            raise FileFormatError(file, expected, number)
        rows.append(values)
    if not rows:
        raise FileFormatError(file, "no relations")
    table = np.array(rows)
    return Relations(table[:, 0], table[:, 1], table[:, [2, 3, 7]], str(file))


def key_to_scans(relations: Relations, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The scan indices (N,) of each relation's two stamps in ``stamps`` (the nearest within
    :data:`STAMP_TOLERANCE`, -1 where none is)."""
    order = np.argsort(stamps, kind="stable")
    ordered = np.asarray(stamps, dtype=float)[order]

    def index(t: np.ndarray) -> np.ndarray:
        pos = np.clip(np.searchsorted(ordered, t), 1, len(ordered) - 1)
        nearer = np.where(np.abs(ordered[pos - 1] - t) <= np.abs(ordered[pos] - t), pos - 1, pos)
        found = np.abs(ordered[nearer] - t) <= STAMP_TOLERANCE
        return np.where(found, order[nearer], -1)

    return index(relations.t1), index(relations.t2)


def relation_errors(
    trajectory: np.ndarray, i: np.ndarray, j: np.ndarray, motion: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each relation's translation (m) and rotation (rad) error for ``trajectory`` (M, 3): the
    relation's motion against the trajectory's pose of scan ``j`` in the frame of scan ``i``."""
    return motion_errors(relative(trajectory[i], trajectory[j]), motion)


def motion_errors(estimated: np.ndarray, motion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The translation (m) and rotation (rad) of ``motion (-) estimated`` for relative poses
    (N, 3): the error of a pairwise estimate (a scan matcher's) against its relation."""
    error = relative(estimated, motion)
    return np.hypot(error[:, 0], error[:, 1]), np.abs(wrap_angle(error[:, 2]))


def summary(errors: np.ndarray) -> dict[str, float]:
    """mean, std, median, p95, max and the mean of the squares of ``errors``."""
    return {
        "mean": float(np.mean(errors)),
        "std": float(np.std(errors)),
        "median": float(np.median(errors)),
        "p95": float(np.percentile(errors, 95)),
        "max": float(np.max(errors)),
        "squared_mean": float(np.mean(errors**2)),
    }


def score_relations(log: ScanLog, trajectory: np.ndarray, relations: Relations) -> dict[str, Any]:
    """The relation error of ``trajectory`` (one pose a scan of ``log``, whose stamps key the
    relations): ``relations`` (the number scored), ``skipped`` (relations with a stamp no scan
    has, or a non-finite pose), ``translation_error_m`` and ``rotation_error_rad``."""
    if len(trajectory) != len(log):
        raise InvalidArgumentError(
            f"trajectory: {len(trajectory)} poses; expected one a scan of the log ({len(log)})"
        )
    i, j = key_to_scans(relations, log.stamps)
    ok = (i >= 0) & (j >= 0)
    ok[ok] = np.isfinite(trajectory[i[ok]]).all(axis=1) & np.isfinite(trajectory[j[ok]]).all(1)
    if not ok.any():
        raise InvalidArgumentError(f"{relations.source}: no relation keys to two scans of the log")
    t, r = relation_errors(trajectory, i[ok], j[ok], relations.motion[ok])
    return {
        "relations": int(ok.sum()),
        "skipped": int((~ok).sum()),
        "translation_error_m": summary(t),
        "rotation_error_rad": summary(r),
    }


def on_raw(poses: np.ndarray, keys: np.ndarray, raw: ScanLog) -> np.ndarray:
    """``poses`` (one a scan of a log whose raw scans are ``keys``, :func:`key_to_raw`; -1
    where none) as a trajectory of ``raw``: one pose a raw scan, NaN where the log has none."""
    trajectory = np.full((len(raw), 3), np.nan)
    ok = keys >= 0
    trajectory[keys[ok]] = poses[ok]
    return trajectory


def closure_errors(relations: Relations) -> tuple[np.ndarray, np.ndarray]:
    """The translation (m) and rotation (rad) closure errors of every triangle of relations
    (i to j, j to k, i to k, keyed by their stamps): ``(i to k) (-) ((i to j) (+) (j to k))``."""
    index = {(a, b): n for n, (a, b) in enumerate(zip(relations.t1, relations.t2, strict=True))}
    after: dict[float, list[int]] = {}
    for n, a in enumerate(relations.t1):
        after.setdefault(float(a), []).append(n)
    triangles = [
        (n, m, index[(relations.t1[n], relations.t2[m])])
        for n, b in enumerate(relations.t2)
        for m in after.get(float(b), [])
        if (relations.t1[n], relations.t2[m]) in index
    ]
    if not triangles:
        return np.zeros(0), np.zeros(0)
    first, second, third = (list(k) for k in zip(*triangles, strict=True))
    chained = compose(relations.motion[first], relations.motion[second])
    return motion_errors(chained, relations.motion[third])


def own_error(relations: Relations) -> dict[str, float]:
    """The relations' own error from their triangles' closures (see the module notes):
    ``triangles``, the closures' median translation and rotation, and one relation's median
    translation (m) and rotation (rad) error, the closures' over sqrt(3)."""
    moved, turned = closure_errors(relations)
    if len(moved) == 0:
        raise InvalidArgumentError(f"{relations.source}: no three relations close a triangle")
    return {
        "triangles": len(moved),
        "closure_translation_median_m": float(np.median(moved)),
        "closure_rotation_median_rad": float(np.median(turned)),
        "translation_median_m": float(np.median(moved) / np.sqrt(3)),
        "rotation_median_rad": float(np.median(turned) / np.sqrt(3)),
    }
