"""Monte Carlo localization on landmarks along a :class:`~sensormodels.io.landmarks.LandmarkLog`,
and the log's noise learned without ground truth.

:func:`track` runs the particle filter ([PR] Table 8.2) with the landmark model ([PR] Table 6.4,
range-only for beacons) and the odometry motion model ([PR] Table 5.6): each odometry increment
moves the particles, then the features taken up to its end weight them.

:func:`calibrate` learns the range's scale, its sigma and the motion noise from the log alone, by
maximum marginal likelihood: the filter's own estimate of log p(z_1:T | parameters), the sum over
updates of the log of the weighted mean likelihood, is maximised one parameter at a time
(bounded Brent on the logarithm, the filter's random draws fixed so that the evidence is a
deterministic function of the parameters). No ground-truth pose enters; a start pose does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize

from ..errors import InvalidArgumentError
from ..models.landmark import LandmarkParams
from ..models.motion_odometry import OdometryMotionModel
from .filter import MonteCarloLocalization

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Track:
    """The filter's estimates ``poses`` ``(T + 1, 3)`` at ``times`` (the log's start and each
    odometry increment's end; NaN where not estimated) and its log evidence (nats)."""

    times: Array
    poses: Array
    log_evidence: float


def track(
    log: Any,
    params: LandmarkParams,
    motion: OdometryMotionModel,
    start: npt.ArrayLike,
    *,
    start_sigma: tuple[float, float, float] = (1.0, 1.0, 0.3),
    n_particles: int = 2000,
    rng: np.random.Generator | int | None = None,
    estimate: bool = True,
) -> Track:
    """The filter along ``log`` from particles drawn around ``start`` (x, y, theta) with
    ``start_sigma``; ``estimate=False`` skips the pose estimates (the evidence only)."""
    model = params.bind(log.landmarks)
    pf = MonteCarloLocalization(None, model, motion, n_particles, rng=rng, max_beams=None)
    pf.initialize(start, np.diag(np.square(start_sigma)))
    ends = np.searchsorted(log.times, log.motion_times, side="right")
    poses = np.full((len(ends) + 1, 3), np.nan)
    poses[0] = pf.estimate()[0]
    begin = 0
    for k, end in enumerate(ends):
        pf.predict(log.motions[k])
        if end > begin:
            pf.update(log.features[begin:end])
            begin = end
        if estimate:
            poses[k + 1] = pf.estimate()[0]
    times = np.concatenate([[log.start_time], log.motion_times])
    return Track(times, poses, pf.log_evidence)


@dataclass(frozen=True)
class Calibration:
    """The learned parameters, their log evidence, and every setting tried with its evidence
    (``trace``: (name, value, log evidence))."""

    params: LandmarkParams
    motion: OdometryMotionModel
    log_evidence: float
    trace: list[tuple[str, float, float]]


def _knobs(params: LandmarkParams) -> dict[str, tuple[float, float]]:
    """The parameters :func:`calibrate` learns, with their search bounds as factors of the
    start: the range's scale within 20 %, sigmas and motion noise within large factors."""
    knobs: dict[str, tuple[float, float]] = {}
    if params.kind != "bearing":
        knobs["range_scale"] = (0.8, 1.25)
        knobs["sigma_range"] = (0.1, 10.0)
    if params.kind != "range":
        knobs["sigma_bearing"] = (0.1, 10.0)
    knobs["rotation_noise"] = (1e-3, 10.0)
    knobs["translation_noise"] = (1e-3, 10.0)
    return knobs


def _with(
    params: LandmarkParams, motion: OdometryMotionModel, name: str, factor: float
) -> tuple[LandmarkParams, OdometryMotionModel]:
    """The two parameter objects with ``name`` scaled by ``factor`` (the motion noise: alpha1,
    alpha2 for rotations, alpha3, alpha4 for translations)."""
    if name == "rotation_noise":
        return params, replace(motion, alpha1=motion.alpha1 * factor, alpha2=motion.alpha2 * factor)
    if name == "translation_noise":
        return params, replace(motion, alpha3=motion.alpha3 * factor, alpha4=motion.alpha4 * factor)
    return replace(params, **{name: getattr(params, name) * factor}), motion


def calibrate(
    log: Any,
    params: LandmarkParams,
    motion: OdometryMotionModel,
    start: npt.ArrayLike,
    *,
    n_particles: int = 500,
    rounds: int = 2,
    tolerance: float = 0.02,
    seed: int = 0,
    **options: Any,
) -> Calibration:
    """Maximum marginal likelihood of ``log`` over the range's scale, the sigmas and the
    motion noise, starting from ``params`` and ``motion`` (see the module notes): ``rounds``
    passes over the parameters, each a bounded Brent search of its logarithm to ``tolerance``
    (0.02: 2 %) with the filter's ``seed`` fixed. ``options`` go to :func:`track`."""
    if int(rounds) < 1:
        raise InvalidArgumentError(f"rounds: {rounds}; expected at least 1")
    trace: list[tuple[str, float, float]] = []
    best = track(log, params, motion, start, n_particles=n_particles, rng=seed, estimate=False)
    evidence = best.log_evidence
    for _ in range(int(rounds)):
        for name, (low, high) in _knobs(params).items():

            def cost(
                u: float,
                name: str = name,
                params: LandmarkParams = params,
                motion: OdometryMotionModel = motion,
            ) -> float:
                p, m = _with(params, motion, name, float(np.exp(u)))
                run = track(log, p, m, start, n_particles=n_particles, rng=seed, estimate=False)
                trace.append((name, float(np.exp(u)), run.log_evidence))
                return -run.log_evidence

            found = _search(cost, np.log(low), np.log(high), tolerance)
            if -found.fun > evidence:
                params, motion = _with(params, motion, name, float(np.exp(found.x)))
                evidence = -float(found.fun)
    return Calibration(params, motion, evidence, trace)


def _search(cost: Callable[[float], float], low: float, high: float, tolerance: float) -> Any:
    return optimize.minimize_scalar(
        cost, bounds=(low, high), method="bounded", options={"xatol": tolerance}
    )
