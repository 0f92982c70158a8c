"""Localization scored against a log's reference poses: running a filter along a log
(:func:`run_localization`), the trajectory's scores (:func:`score_trajectory`), the estimate
refined by scan matching, and the relocalization threshold calibrated on a log
(:func:`fit_threshold`). Evaluation: the library never imports it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import wrap_angle
from ..grid import OccupancyGrid
from ..io.amcl import AmclSettings, read_amcl
from ..learning import require_poses
from ..localization import KLDSampling, MonteCarloLocalization, Relocalization
from ..matching import refined, refiner
from ..models.motion_velocity import VelocityMotionModel
from ..scan import ScanLog


def fit_threshold(
    log: ScanLog,
    grid: OccupancyGrid,
    settings: AmclSettings | None = None,
    quantile: float = 0.01,
) -> float:
    """A :class:`Relocalization` threshold: the ``quantile`` over ``log``'s scans of the fit a
    filter with ``settings`` sees at the reference poses, the log-likelihood per scored beam of
    ``max_beams`` beams. For a learned model, pass the scans it was learned from (they carry
    the reference poses already used)."""
    if not 0.0 < quantile < 1.0:
        raise InvalidArgumentError(f"quantile: {quantile}; expected a fraction in (0, 1)")
    poses = require_poses(log)
    settings = settings or read_amcl("sensormodels-defaults", log.range_max)
    sensor = settings.laser.bind(grid)
    beams = settings.max_beams
    fits = []
    for k in range(len(log)):
        scan = log.scan(k)
        scored = sensor.counts(scan, max_beams=beams)["scored"]
        if scored > 0:
            ll = sensor.log_likelihood(
                scan, poses[k][None], sensor_pose=log.sensor_pose, max_beams=beams
            )
            fits.append(float(ll[0]) / scored)
    if not fits:
        raise InvalidArgumentError(f"{log.source}: no scan with a beam to score")
    return float(np.quantile(fits, quantile))


def run_localization(
    log: ScanLog,
    grid: OccupancyGrid,
    settings: AmclSettings | None = None,
    particles: int = 5000,
    global_start: bool = False,
    rng: np.random.Generator | int | None = 0,
    progress: Any = None,
    refine: bool = True,
    kld: KLDSampling | None = None,
    on_step: Any = None,
    recovery: tuple[float, float] | None = None,
    min_ess: float | None = None,
    relocalize: Relocalization | None = None,
    velocity: VelocityMotionModel | None = None,
) -> tuple[dict[str, Any], np.ndarray]:
    """Localize along ``log`` on ``grid`` from its raw odometry, scored against its reference
    poses (which the filter never sees): converged = within 0.2 m and 0.1 rad of the reference
    and staying there to the end. Tracking starts from a Gaussian (0.1 m, 0.05 rad) around the
    first reference pose; ``global_start`` spreads the particles over the free cells.
    ``settings`` (:func:`sensormodels.io.amcl.read_amcl`; default the sensormodels-defaults
    preset's likelihood field) give the laser model, the odometry
    noise, the beams and the tempering. ``refine`` reports each estimate refined by
    :func:`~sensormodels.matching.refiner` (the particles are left as they are).
    ``on_step(k, mcl, estimate)`` is called after each scan (for animations). ``velocity``
    (a :class:`~sensormodels.VelocityMotionModel`) drives the filter by the velocities the
    log reports instead ([PR] Table 5.3 on :meth:`ScanLog.velocity_controls`). Returns the
    scores and the (M, 3) estimates."""
    reference = require_poses(log)
    if velocity is None and log.odometry_end is None:
        raise InvalidArgumentError(f"{log.source}: no odometry to drive the filter")
    if velocity is not None and log.velocity_status() == "absent":
        raise InvalidArgumentError(f"{log.source}: no velocities to drive the filter")
    motion = log.odometry_motion() if velocity is None else log.velocity_controls()
    settings = settings or read_amcl("sensormodels-defaults", log.range_max)
    x, y = grid.extent[:2], grid.extent[2:]
    inside = (reference[:, 0] >= x[0]) & (reference[:, 0] <= x[1])
    inside &= (reference[:, 1] >= y[0]) & (reference[:, 1] <= y[1])
    if not inside.all():
        raise InvalidArgumentError(
            f"map: {int((~inside).sum())} of the log's {len(log)} poses lie outside it"
        )
    mcl = settings_filter(
        settings,
        grid,
        log,
        particles,
        rng,
        motion=velocity,
        kld=kld,
        recovery=recovery,
        min_ess=min_ess,
        relocalize=relocalize,
    )
    if global_start:
        mcl.initialize_global()
    else:
        mcl.initialize(reference[0], np.diag([0.1, 0.1, 0.05]) ** 2)
    matcher = refiner(grid, log.range_max) if refine else None
    estimates, counts, relocalized_at, seconds = [], [], [], 0.0
    for k in range(len(log)):
        start = time.perf_counter()
        if k > 0 and np.isfinite(motion[k]).all():
            mcl.predict(motion[k])
        before = mcl.relocalized
        mcl.update(log.scan(k))
        seconds += time.perf_counter() - start
        if mcl.relocalized > before:
            relocalized_at.append(k)
        estimate = mcl.estimate()[0]
        if matcher is not None:
            estimate = refined(matcher, log.scan(k), estimate, log.sensor_pose)
        estimates.append(estimate)
        counts.append(len(mcl.particles))
        if on_step is not None:
            on_step(k, mcl, estimate)
        if progress is not None:
            progress(k + 1, len(log))
    est = np.array(estimates)
    return score_trajectory(est, reference) | {
        "ms_per_update": 1e3 * seconds / len(log),
        "particles_median": float(np.median(counts)),
        "relocalized": mcl.relocalized,
        "relocalized_at_scan": relocalized_at,
    }, est


def settings_filter(
    settings: AmclSettings,
    grid: OccupancyGrid,
    log: ScanLog,
    particles: int,
    rng: np.random.Generator | int | None,
    motion: Any = None,
    **options: Any,
) -> MonteCarloLocalization:
    """The filter ``settings`` describe on ``grid`` for ``log``'s laser: their laser model,
    beams and tempering, their odometry noise (or ``motion``), ``options`` as
    :class:`~sensormodels.localization.MonteCarloLocalization` takes them."""
    return MonteCarloLocalization(
        grid,
        settings.laser.bind(grid),
        settings.motion if motion is None else motion,
        particles,
        sensor_pose=log.sensor_pose,
        max_beams=settings.max_beams,
        tempering=settings.tempering,
        rng=rng,
        **options,
    )


def track(
    log: ScanLog,
    grid: OccupancyGrid,
    start: np.ndarray,
    first: int = 0,
    settings: AmclSettings | None = None,
    particles: int = 3000,
    rng: int = 0,
) -> np.ndarray:
    """The filter tracking ``log`` on ``grid`` from robot pose ``start`` at scan ``first``
    (a Gaussian of 5 cm / 0.02 rad around it), driven by the log's raw odometry: the (M, 3)
    estimates refined as :func:`run_localization`'s, NaN before ``first``. No reference poses
    needed: what the SLAM benchmark's relations score (``benchmark relations --method
    localize``)."""
    settings = settings or read_amcl("sensormodels-defaults", log.range_max)
    mcl = settings_filter(settings, grid, log, particles, rng)
    mcl.initialize(np.asarray(start, dtype=float), np.diag([0.05, 0.05, 0.02]) ** 2)
    motion, matcher = log.odometry_motion(), refiner(grid, log.range_max)
    out = np.full((len(log), 3), np.nan)
    for k in range(first, len(log)):
        if k > first and np.isfinite(motion[k]).all():
            mcl.predict(motion[k])
        mcl.update(log.scan(k))
        out[k] = refined(matcher, log.scan(k), mcl.estimate()[0], log.sensor_pose)
    return out


def score_trajectory(estimates: np.ndarray, reference: np.ndarray) -> dict[str, Any]:
    """Converged = within 0.2 m and 0.1 rad of the reference and staying there to the end;
    the scan it happened at and the RMSE from there on (None if it never did). Also the first
    scan within those bounds and the share of scans within them from there on (a filter that
    converged early but strays at a few scans where the map disagrees with the reference)."""
    err_t = np.hypot(*(estimates[:, :2] - reference[:, :2]).T)
    err_r = np.abs(wrap_angle(estimates[:, 2] - reference[:, 2]))
    good = (err_t <= 0.2) & (err_r <= 0.1)
    bad = np.flatnonzero(~good)
    at = 0 if bad.size == 0 else int(bad[-1] + 1)
    converged = at < len(estimates)
    after = slice(at, None)
    first = int(np.argmax(good)) if good.any() else None
    return {
        "first_within_at_scan": first,
        "within_after_first": float(good[first:].mean()) if first is not None else None,
        "rmse_after_first_m": (
            float(np.sqrt(np.mean(err_t[first:] ** 2))) if first is not None else None
        ),
        "converged": bool(converged),
        "converged_at_scan": at if converged else None,
        "rmse_m": float(np.sqrt(np.mean(err_t[after] ** 2))) if converged else None,
        "rmse_rad": float(np.sqrt(np.mean(err_r[after] ** 2))) if converged else None,
    }
