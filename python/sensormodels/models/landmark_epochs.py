"""The landmark model's noise learned without robot poses, from the features seen together
(an epoch: one image, one ranging round), and the audit of the landmark map those features allow.

Two or more range-bearing features of one epoch fix the robot's pose
(:func:`sensormodels.triangulation.locate`) with 2K - 3 degrees of freedom to spare, and their
residuals measure the noise. The sigmas of eq. 6.40 are then variance components (Förstner's
estimate): sigma_range^2 = sum e_range^2 / sum (1 - h), the same for bearings, with h the
leverages (the diagonal of the whitened Jacobian's hat matrix) at the pose solved with the
current sigmas, iterated to a fixed point. An epoch whose normalised innovation squared exceeds
the 99.9 % point of its chi-square distribution is a gross error (a wrong barcode) and is left
out of the estimate, and counted. The same NIS, under sigmas fitted on another robot, is the
model's consistency check (:func:`epoch_nis`).

The audit (:func:`disagreeing_landmarks`): two landmarks seen in one epoch are, in the robot's
frame, as far apart as on the map, whatever the pose. A landmark whose distances to the others
mostly disagree is misplaced on the map (or its id is another's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import stats

from ..errors import InvalidArgumentError
from ..fit import FitResult
from ..triangulation import locate, range_bearing_residuals
from .landmark import LandmarkMap, LandmarkParams

Array = npt.NDArray[np.float64]
#: Epochs beyond this chi-square quantile are gross errors.
GROSS = 0.999


@dataclass(frozen=True)
class EpochResiduals:
    """Per epoch: its NIS under the sigmas and its degrees of freedom (2K - 3); over the kept
    epochs' features: the residuals and leverages of ranges and of bearings."""

    nis: Array
    dof: Array
    range_residuals: Array
    bearing_residuals: Array
    range_leverage: Array
    bearing_leverage: Array


def _solve(landmarks: LandmarkMap, f: Array, sigmas: tuple[float, float]) -> tuple[Array, Array]:
    """One epoch's whitened residuals ``(2K,)`` and leverages at its located pose."""
    pts = landmarks.xy[f[:, 3].astype(int)]
    pose = locate(pts, f[:, 0], f[:, 1], *sigmas).estimate
    e, jac = range_bearing_residuals(pts, f[:, 0], f[:, 1], pose)
    w = np.repeat(1 / np.asarray(sigmas), len(f))
    j = w[:, None] * jac
    leverage = np.einsum("ij,jk,ik->i", j, np.linalg.pinv(j.T @ j), j)
    return e, leverage


def epoch_residuals(
    landmarks: LandmarkMap,
    features: Array,
    epochs: list[npt.NDArray[np.int64]],
    sigmas: tuple[float, float],
) -> EpochResiduals:
    """Each epoch located and scored under ``sigmas`` (range, bearing); the features of the
    epochs within the gross-error gate pooled."""
    nis, dof, parts = [], [], []
    for idx in epochs:
        f = features[idx]
        e, h = _solve(landmarks, f, sigmas)
        k = len(f)
        nis.append(float(np.sum((e[:k] / sigmas[0]) ** 2 + (e[k:] / sigmas[1]) ** 2)))
        dof.append(2 * k - 3)
        parts.append((e[:k], e[k:], h[:k], h[k:]))
    nis_a, dof_a = np.array(nis), np.array(dof, dtype=float)
    kept = [p for p, ok in zip(parts, nis_a <= stats.chi2.ppf(GROSS, dof_a), strict=True) if ok]
    pooled = [np.concatenate([p[c] for p in kept] or [np.zeros(0)]) for c in range(4)]
    return EpochResiduals(nis_a, dof_a, *pooled)


def fit_from_epochs(
    landmarks: LandmarkMap,
    features: npt.ArrayLike,
    epochs: list[npt.NDArray[np.int64]],
    start: tuple[float, float] = (0.1, 0.05),
    iterations: int = 30,
    tolerance: float = 1e-3,
) -> FitResult[LandmarkParams]:
    """sigma_range and sigma_bearing of range-bearing ``features`` ``(K, 4)`` grouped in
    ``epochs`` (index arrays, two or more features each), by the variance components of the
    module notes, iterated until neither sigma moves by ``tolerance`` (relative); ``skipped``
    counts the epochs left out as gross errors."""
    f = np.asarray(features, dtype=float)
    epochs = [np.asarray(e) for e in epochs if len(e) >= 2]
    if not epochs:
        raise InvalidArgumentError("epochs: none with two or more features to fit from")
    sigmas, trace, converged = start, [], False
    for _ in range(int(iterations)):
        res = epoch_residuals(landmarks, f, epochs, sigmas)
        if res.range_residuals.size == 0:
            raise InvalidArgumentError(
                "epochs: every epoch is a gross error under the start sigmas"
            )
        new = (
            float(np.sqrt(np.sum(res.range_residuals**2) / np.sum(1 - res.range_leverage))),
            float(np.sqrt(np.sum(res.bearing_residuals**2) / np.sum(1 - res.bearing_leverage))),
        )
        trace.append(float(np.mean(res.nis / res.dof)))
        converged = (
            max(abs(np.log(new[0] / sigmas[0])), abs(np.log(new[1] / sigmas[1]))) < tolerance
        )
        sigmas = new
        if converged:
            break
    gross = int(np.sum(res.nis > stats.chi2.ppf(GROSS, res.dof)))
    params = LandmarkParams(sigmas[0], sigmas[1], kind="range-bearing")
    return FitResult(params, converged, len(trace), trace, skipped=gross)


def epoch_nis(
    landmarks: LandmarkMap,
    features: npt.ArrayLike,
    epochs: list[npt.NDArray[np.int64]],
    params: LandmarkParams,
) -> tuple[Array, Array]:
    """The NIS of each epoch under ``params`` and its degrees of freedom (2K - 3): chi-square
    distributed where the model is right."""
    f = np.asarray(features, dtype=float)
    res = epoch_residuals(landmarks, f, epochs, (params.sigma_range, params.sigma_bearing))
    return res.nis, res.dof


def disagreeing_landmarks(
    landmarks: LandmarkMap,
    features: npt.ArrayLike,
    epochs: list[npt.NDArray[np.int64]],
    tolerance: float = 0.5,
    share: float = 0.5,
) -> list[int]:
    """The rows of landmarks whose measured distances to the others seen with them disagree
    with the map's by more than ``tolerance`` (m) in more than ``share`` of the pairs, worst
    first (each one found leaves the pairs of the rest)."""
    f = np.asarray(features, dtype=float)
    pairs = []
    for idx in epochs:
        seen = f[idx, 0:1] * np.column_stack([np.cos(f[idx, 1]), np.sin(f[idx, 1])])
        rows = f[idx, 3].astype(int)
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                measured = np.hypot(*(seen[a] - seen[b]))
                mapped = np.hypot(*(landmarks.xy[rows[a]] - landmarks.xy[rows[b]]))
                pairs.append((rows[a], rows[b], abs(measured - mapped) > tolerance))
    bad: list[int] = []
    table = np.array(pairs, dtype=int).reshape(-1, 3)
    while len(table):
        count = np.bincount(table[:, :2].ravel(), minlength=len(landmarks))
        wrong = np.bincount(
            table[:, :2].ravel(), weights=np.repeat(table[:, 2], 2), minlength=len(landmarks)
        )
        worst = int(np.argmax(np.where(count > 0, wrong / np.maximum(count, 1), -1)))
        if wrong[worst] <= share * count[worst]:
            break
        bad.append(worst)
        table = table[(table[:, 0] != worst) & (table[:, 1] != worst)]
    return bad
