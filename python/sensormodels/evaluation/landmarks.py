"""The landmark models on real logs, scored where the logs allow it.

- CMU Plaza (:func:`evaluate_plaza`): the range-only particle filter's noise learned from the
  log alone (:func:`sensormodels.localization.landmark_tracking.calibrate`), then the filter run
  and its position error against the ground truth, at every odometry step of the run; dead
  reckoning from the same start beside it, and the filter with the noise fitted on the ground
  truth (an oracle: what the learned noise gives up).
- UTIAS MRCLAM (:func:`evaluate_mrclam`): the map audited, the noise fitted on each robot's
  epochs without poses (:mod:`sensormodels.models.landmark_epochs`) and the NIS of each robot
  under the other's noise (data the fit did not see) against its chi-square distribution.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ..errors import FileFormatError
from ..io.landmarks import LandmarkLog, read_mrclam, read_plaza
from ..localization.landmark_tracking import calibrate, track
from ..models.landmark import LandmarkParams
from ..models.landmark_epochs import disagreeing_landmarks, epoch_nis, fit_from_epochs
from ..models.motion_odometry import OdometryMotionModel

#: The Plaza filter's start: the parameters it learns from (eq. 6.40, nav2's motion noise).
PLAZA_START = LandmarkParams(sigma_range=1.0, kind="range")


def _rmse(poses: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((poses[:, :2] - truth[:, 1:3]) ** 2, axis=1))))


def _truth_at(log: LandmarkLog, times: np.ndarray) -> np.ndarray:
    gt = log.ground_truth
    assert gt is not None
    return np.column_stack([times, *(np.interp(times, gt[:, 0], gt[:, k]) for k in (1, 2, 3))])


def oracle_params(log: LandmarkLog) -> LandmarkParams:
    """The range noise and calibration fitted on the ground truth (not used by the filter
    that is scored, shown beside it)."""
    truth = _truth_at(log, log.times)
    return LandmarkParams.fit(
        log.features, truth[:, 1:], log.landmarks, kind="range", calibrate=True
    ).params


def evaluate_plaza(
    path: str | Path, seed: int = 0, n_particles: int = 2000, search_particles: int = 500
) -> dict[str, Any]:
    """The Plaza run scored (see the module notes); ``trajectories`` holds the estimates."""
    log = read_plaza(path)
    if log.ground_truth is None:
        raise FileFormatError(path, "no ground truth to score against")
    start = log.ground_truth[0, 1:]
    learned = calibrate(
        log, PLAZA_START, OdometryMotionModel(), start, n_particles=search_particles, seed=seed
    )
    run = track(log, learned.params, learned.motion, start, n_particles=n_particles, rng=seed)
    truth = _truth_at(log, run.times)
    dead = log.dead_reckoning(start)
    oracle = oracle_params(log)
    checked = track(log, oracle, learned.motion, start, n_particles=n_particles, rng=seed)
    p = learned.params
    return {
        "rmse_m": _rmse(run.poses, truth),
        "steps": len(run.times),
        "dead_reckoning_rmse_m": _rmse(dead, truth),
        "oracle_rmse_m": _rmse(checked.poses, truth),
        "learned": {
            "range_scale": p.range_scale,
            "sigma_range": p.sigma_range,
            "alphas": [
                learned.motion.alpha1,
                learned.motion.alpha2,
                learned.motion.alpha3,
                learned.motion.alpha4,
            ],
            "log_evidence": learned.log_evidence,
            "filter_runs": len(learned.trace) + 1,
        },
        "oracle": {
            "range_scale": oracle.range_scale,
            "range_bias": oracle.range_bias,
            "sigma_range": oracle.sigma_range,
        },
        "ranges": len(log.times),
        "notes": log.notes,
        "trajectories": {
            "times": run.times,
            "filter": run.poses,
            "dead_reckoning": dead,
            "truth": truth,
        },
    }


def _robots(path: Path) -> list[int]:
    found = sorted(int(p.name[5:-16]) for p in path.glob("Robot*_Measurement.dat"))
    if not found:
        raise FileFormatError(path, "no RobotN_Measurement.dat files")
    return found


def _coverage(nis: np.ndarray, dof: np.ndarray) -> dict[str, float]:
    """The share of epochs within each chi-square quantile (what a consistent model gives)."""
    return {f"{q:g}": float(np.mean(nis <= stats.chi2.ppf(q, dof))) for q in (0.5, 0.9, 0.95, 0.99)}


def evaluate_mrclam(path: str | Path) -> dict[str, Any]:
    """MRCLAM scored (see the module notes): the sigmas fitted on every robot's epochs, and
    ``nis_mean``, the mean NIS per degree of freedom (1 for a consistent model) of each robot
    under the sigmas of the others, averaged over robots."""
    root = Path(path)
    logs = {r: read_mrclam(root, r) for r in _robots(root)}
    landmarks = next(iter(logs.values())).landmarks
    all_features = np.vstack([log.features for log in logs.values()])
    offsets = np.cumsum([0] + [len(log.times) for log in logs.values()])
    # Each robot's epochs as rows of all_features.
    shifted = {
        r: [e + o for e in log.epochs()]
        for (r, log), o in zip(logs.items(), offsets[:-1], strict=True)
    }
    bad = disagreeing_landmarks(landmarks, all_features, [e for v in shifted.values() for e in v])
    usable = {
        r: [e for e in v if not np.isin(all_features[e, 3].astype(int), bad).any()]
        for r, v in shifted.items()
    }
    everyone = [e for v in usable.values() for e in v]
    pooled = fit_from_epochs(landmarks, all_features, everyone)
    own = {r: fit_from_epochs(landmarks, all_features, usable[r]) for r in logs}
    robots: dict[str, Any] = {}
    for r, log in logs.items():
        rest = [q for q in logs if q != r]
        held = (
            own[rest[0]]
            if len(rest) == 1
            else fit_from_epochs(landmarks, all_features, [e for q in rest for e in usable[q]])
        ).params
        nis, dof = epoch_nis(landmarks, all_features, usable[r], held)
        robots[str(r)] = {
            "fitted_on": rest,
            "sigma_range": own[r].params.sigma_range,
            "sigma_bearing": own[r].params.sigma_bearing,
            "epochs": len(usable[r]),
            "gross_epochs": own[r].skipped,
            "nis_per_dof": float(np.mean(nis / dof)),
            "within_quantile": _coverage(nis, dof),
            "notes": log.notes,
        }
    return {
        "sigma_range": pooled.params.sigma_range,
        "sigma_bearing": pooled.params.sigma_bearing,
        "nis_mean": float(np.mean([v["nis_per_dof"] for v in robots.values()])),
        "disagreeing_landmarks": [int(landmarks.ids[b]) for b in bad],
        "epochs": len(everyone),
        "gross_epochs": pooled.skipped,
        "robots": robots,
    }
