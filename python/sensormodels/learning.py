"""Learning the beam model from a robot's own log and map, and the odometry's noise.

The readings of a log are paired with their expected ranges z*, ray cast in the map from the
log's reference poses (the corrected logs' SLAM poses), and handed to the EM fit
(:func:`sensormodels.models.beam.fit_beam_em`). Here also: per-angle fits (by beam bearing,
and by angle of incidence on the wall, "different models should be learned for different
angles at which the sensor beam hits the obstacle"). The held-out protocol that scores them is
evaluation (:mod:`sensormodels.evaluation.held_out`). The odometry's alphas are learned on the
steps a nav2 filter takes (:func:`motion_steps`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import presets
from ._validation import choice
from .errors import InvalidArgumentError, SensorModelsError
from .fit import FitResult
from .geometry import compose, end_points, relative, wrap_angle
from .grid import OccupancyGrid
from .models.beam import BeamParams, fit_beam_em
from .models.beam_incidence import IncidenceParams, WallNormals
from .models.likelihood_field import LikelihoodFieldParams, distance_log_likelihood
from .models.motion_odometry import OdometryMotionModel
from .raycast import RayCaster, distance_transform
from .scan import BeamClass, ScanLog, classify


@dataclass(frozen=True)
class BeamData:
    """Readings of some scans paired with their expected ranges, one entry per scored beam.

    ``z`` are the readings (+inf for no return), ``z_exp`` the ray-cast expected ranges,
    ``bearing`` the beam's angle in the sensor frame, ``scan`` the scan index in the log, and
    ``heading`` the beam's world heading. ``skipped`` counts beams left out by their REP-117
    class (invalid, too close).
    """

    z: np.ndarray
    z_exp: np.ndarray
    bearing: np.ndarray
    heading: np.ndarray
    scan: np.ndarray
    max_range: float
    skipped: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.z.size)

    def subset(self, keep: np.ndarray) -> BeamData:
        return BeamData(
            self.z[keep],
            self.z_exp[keep],
            self.bearing[keep],
            self.heading[keep],
            self.scan[keep],
            self.max_range,
            dict(self.skipped),
        )


def require_poses(log: ScanLog) -> np.ndarray:
    """The log's reference poses (corrected, or tracked on the map by :mod:`sensormodels.tuning`),
    or an error saying it has none to learn or score against."""
    if log.poses is None or log.pose_kind not in ("corrected", "tracked"):
        raise SensorModelsError(
            f"{log.source}: no reliable poses (poses: {log.pose_kind}); learning and scoring "
            "need a log with a corrected reference trajectory"
        )
    return log.poses


def beam_data(
    log: ScanLog,
    grid: OccupancyGrid,
    scans: np.ndarray | None = None,
    method: str = "exact",
    **caster_options: Any,
) -> BeamData:
    """The readings of ``scans`` (default all) with z* ray cast by ``method`` from the log's
    poses (the sensor's mounting pose composed), at the log's max range."""
    poses = require_poses(log)
    idx = np.arange(len(log)) if scans is None else np.asarray(scans, dtype=int)
    caster = RayCaster(grid, method, max_range=log.range_max, **caster_options)
    z_exp = caster.cast(poses[idx], log.angles, log.sensor_pose)
    z = log.ranges[idx]
    kind = classify(z, log.range_min, log.range_max)
    keep = (kind == BeamClass.VALID) | (kind == BeamClass.NO_RETURN)
    readings = np.where(kind == BeamClass.NO_RETURN, np.inf, z)
    bearing = np.broadcast_to(log.angles, z.shape)
    mount = log.sensor_pose
    heading = (poses[idx, 2] + mount[2])[:, None] + bearing
    skipped = {
        "invalid": int((kind == BeamClass.INVALID).sum()),
        "too_close": int((kind == BeamClass.TOO_CLOSE).sum()),
    }
    return BeamData(
        readings[keep],
        z_exp[keep],
        bearing[keep],
        heading[keep],
        np.broadcast_to(idx[:, None], z.shape)[keep],
        log.range_max,
        skipped,
    )


def incidence_angles(
    grid: OccupancyGrid, data: BeamData, poses: np.ndarray, sensor_pose: np.ndarray
) -> np.ndarray:
    """Angle between each beam of ``data`` and the normal of the wall it is expected to hit, in
    [0, pi/2] (0 = head-on); NaN for beams that hit nothing (z* at max range) or where the
    wall's direction is undefined (:class:`~sensormodels.models.beam_incidence.WallNormals`)."""
    sensor = compose(poses[data.scan], np.asarray(sensor_pose, dtype=float))
    return WallNormals(grid).incidence(sensor[:, :2], data.heading, data.z_exp, data.max_range)


@dataclass(frozen=True)
class AngleFit:
    """One bin of a per-angle fit: its angle range (radians), beam count and fit."""

    low: float
    high: float
    beams: int
    fit: FitResult


def fit_by_angle(
    data: BeamData, angle: np.ndarray, bins: int | np.ndarray = 9, min_beams: int = 2000
) -> list[AngleFit]:
    """One EM fit per angle bin (``bins`` equal bins over the finite angles, or edges);
    bins with fewer than ``min_beams`` beams are left out."""
    finite = np.isfinite(angle)
    if not finite.any():
        raise InvalidArgumentError("angle: no finite angles to bin")
    edges = (
        np.linspace(angle[finite].min(), angle[finite].max() + 1e-9, int(bins) + 1)
        if np.ndim(bins) == 0
        else np.asarray(bins, dtype=float)
    )
    out = []
    for low, high in itertools.pairwise(edges):
        keep = finite & (angle >= low) & (angle < high)
        if keep.sum() >= min_beams:
            fit = fit_beam_em(data.z[keep], data.z_exp[keep], data.max_range)
            out.append(AngleFit(float(low), float(high), int(keep.sum()), fit))
    return out


def end_point_distances(
    log: ScanLog,
    grid: OccupancyGrid,
    scans: np.ndarray | None = None,
    max_distance: float = presets.NAV2["laser_likelihood_max_dist"],
) -> np.ndarray:
    """Distance (metres, capped) from each valid, non-max reading's end point to the nearest
    occupied cell of ``grid``, the cell's value as the likelihood field looks it up; end points
    off the map count as ``max_distance``. For :meth:`LikelihoodFieldParams.fit`."""
    poses = require_poses(log)
    idx, z, keep = _end_point_readings(log, scans)
    pts = end_points(np.where(keep, z, 0.0), log.angles, poses[idx], log.sensor_pose)[keep]
    d = distance_transform(grid, unknown="free", max_distance=max_distance).astype(np.float64)
    cells = grid.world_to_cell(pts)
    on = grid.contains(cells)
    out = np.full(len(pts), float(max_distance))
    out[on] = d[cells[on, 1], cells[on, 0]]
    return out


#: The beam models :func:`select_beam_model` chooses among: [PR]'s one sigma_hit, the range law,
#: and a model a bin of incidence angle (each bin of the range law).
CANDIDATES = ("constant", "linear", "incidence")


@dataclass(frozen=True)
class Selection:
    """The beam model :func:`select_beam_model` chose (``name``), fitted on all the scans it
    was given, and each candidate's validation score (mean log-likelihood a beam)."""

    name: str
    model: BeamParams | IncidenceParams
    scores: dict[str, float]


def fit_candidate(
    name: str, data: BeamData, grid: OccupancyGrid, log: ScanLog
) -> BeamParams | IncidenceParams:
    """The beam model ``name`` (one of :data:`CANDIDATES`) learned from ``data``, readings of
    ``log`` on ``grid``."""
    if name == "incidence":
        phi = incidence_angles(grid, data, require_poses(log), log.sensor_pose)
        return IncidenceParams.fit(data.z, data.z_exp, phi, data.max_range)
    return fit_beam_em(data.z, data.z_exp, data.max_range, sigma_law=name).params


def score_candidate(
    model: BeamParams | IncidenceParams, data: BeamData, grid: OccupancyGrid, log: ScanLog
) -> float:
    """Mean log p(z | z*) a beam of ``data`` under ``model`` (the incidence from ``grid``)."""
    if isinstance(model, IncidenceParams):
        phi = incidence_angles(grid, data, require_poses(log), log.sensor_pose)
        return float(model.logpdf(data.z, data.z_exp, phi).mean())
    return float(model.logpdf(data.z, data.z_exp).mean())


def select_beam_model(
    log: ScanLog,
    grid: OccupancyGrid,
    scans: np.ndarray | None = None,
    candidates: tuple[str, ...] = CANDIDATES,
) -> Selection:
    """The richest beam model only where it wins: each candidate learned on every other scan of
    ``scans`` (default all) and scored on the rest, the best refitted on all of them. The
    candidates nest (a constant sigma is the range law with slope 0, one law is every bin's),
    so a richer model loses only where the data do not support it."""
    for name in candidates:
        choice("candidates", name, CANDIDATES)
    idx = np.arange(len(log)) if scans is None else np.asarray(scans, dtype=int)
    if len(idx) < 2:
        raise InvalidArgumentError(f"scans: {len(idx)}; expected at least 2 to validate on")
    learn, check = beam_data(log, grid, idx[0::2]), beam_data(log, grid, idx[1::2])
    scores = {
        n: score_candidate(fit_candidate(n, learn, grid, log), check, grid, log) for n in candidates
    }
    best = max(scores, key=scores.__getitem__)
    return Selection(best, fit_candidate(best, beam_data(log, grid, idx), grid, log), scores)


def _end_point_readings(
    log: ScanLog, scans: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scans' indices, their readings (S, K) and which are valid, non-max: the readings
    the likelihood field scores."""
    idx = np.arange(len(log)) if scans is None else np.asarray(scans, dtype=int)
    z = log.ranges[idx]
    return idx, z, classify(z, log.range_min, log.range_max) == BeamClass.VALID


def end_point_ranges(log: ScanLog, scans: np.ndarray | None = None) -> np.ndarray:
    """The readings of :func:`end_point_distances`' end points, in its order (for the field's
    range law)."""
    _, z, keep = _end_point_readings(log, scans)
    return np.asarray(z[keep], dtype=float)


def fit_field(
    log: ScanLog,
    grid: OccupancyGrid,
    scans: np.ndarray | None = None,
    sigma_law: str = "constant",
) -> FitResult[LikelihoodFieldParams]:
    """Table 6.3's field learned from ``scans`` of ``log`` at its reference poses (its
    end-point distances, sigma_hit held at least half a cell: poses matched to the map put
    most end points at distance 0, where the unbounded fit collapses), with ``sigma_law``."""
    d = end_point_distances(log, grid, scans)
    z = end_point_ranges(log, scans) if sigma_law == "linear" else None
    floor = grid.resolution / 2
    return LikelihoodFieldParams.fit(
        d, log.range_max, ranges=z, sigma_law=sigma_law, min_sigma=floor
    )


def select_field_law(
    log: ScanLog, grid: OccupancyGrid, scans: np.ndarray | None = None
) -> tuple[str, dict[str, float]]:
    """The field's law that scores higher (:func:`distance_log_likelihood`) on every other
    scan of ``scans`` when learned on the rest, and each law's score."""
    idx = np.arange(len(log)) if scans is None else np.asarray(scans, dtype=int)
    learn, check = idx[0::2], idx[1::2]
    d, z = end_point_distances(log, grid, check), end_point_ranges(log, check)
    scores = {}
    for law in ("constant", "linear"):
        params = fit_field(log, grid, learn, law).params
        scores[law] = distance_log_likelihood(params, d, z)
    return max(scores, key=scores.__getitem__), scores


def fit_laser(
    log: ScanLog, grid: OccupancyGrid, kind: str, scans: np.ndarray | None = None
) -> FitResult[Any]:
    """The laser model ``kind`` (``beam`` or ``likelihood_field``) learned from ``scans``
    (default all) of ``log`` at its reference poses: [PR] Table 6.2's EM on the readings and
    their z*, or Table 6.3's on the end-point distances with sigma_hit held at least half a cell
    (poses matched to the map put most end points at distance 0, where the unbounded fit
    collapses)."""
    if kind == "beam":
        data = beam_data(log, grid, scans)
        return BeamParams.fit(data.z, data.z_exp, log.range_max)
    return fit_field(log, grid, scans)


def motion_steps(
    log: ScanLog,
    min_distance: float = presets.NAV2["update_min_d"],
    min_angle: float = presets.NAV2["update_min_a"],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The steps a nav2 filter would take along ``log``: the odometry's motions composed from
    scan to scan until they reach ``min_distance`` metres or ``min_angle`` radians (nav2's
    ``update_min_d`` and ``update_min_a``). Returns the scan each step starts and ends at and its
    motion (K, 3), in the frame of its start; scans without odometry end a step unmeasured
    (it is dropped)."""
    motion = log.odometry_motion()
    starts, ends, motions = [], [], []
    start, acc = 0, np.zeros(3)
    for t in range(1, len(log)):
        if not np.isfinite(motion[t]).all():
            start, acc = t, np.zeros(3)
            continue
        acc = compose(acc, motion[t])
        if np.hypot(acc[0], acc[1]) >= min_distance or abs(wrap_angle(acc[2])) >= min_angle:
            starts.append(start)
            ends.append(t)
            motions.append(acc)
            start, acc = t, np.zeros(3)
    return np.array(starts, dtype=int), np.array(ends, dtype=int), np.array(motions).reshape(-1, 3)


def update_scans(log: ScanLog) -> np.ndarray:
    """The scans of ``log`` a nav2 filter updates at with nav2's default thresholds: the first
    and the ends of :func:`motion_steps`, by index (a log's stamps can repeat)."""
    return np.concatenate([[0], motion_steps(log)[1]]).astype(int)


def fit_velocity_scale(log: ScanLog, max_dt: float = 1.0) -> tuple[float, float]:
    """The factors (k_v, k_w) that turn the velocities ``log`` reports into m/s and rad/s:
    the least-squares fit of the reference poses' steps (forward motion, turn) to v dt and
    w dt over the steps with a velocity control (:meth:`ScanLog.velocity_controls`). A log
    in SI units gives about (1, 1); the raw FR079 benchmark log's tv is in m/s (0.994) but its
    rv is not rad/s (479: its turns are 1/479 of what its poses turn)."""
    reference = require_poses(log)
    controls = log.velocity_controls(max_dt)[1:]
    step = relative(reference[:-1], reference[1:])
    ok = np.isfinite(controls).all(axis=1) & np.isfinite(step).all(axis=1)
    v, w = controls[ok, 0] * controls[ok, 2], controls[ok, 1] * controls[ok, 2]
    if not ((v**2).sum() > 0 and (w**2).sum() > 0):
        raise InvalidArgumentError(f"{log.source}: no moving steps with velocities to fit")
    k_v = float((v * step[ok, 0]).sum() / (v**2).sum())
    k_w = float((w * step[ok, 2]).sum() / (w**2).sum())
    return k_v, k_w


def fit_motion(
    log: ScanLog,
    poses: np.ndarray | None = None,
    scans: np.ndarray | None = None,
    reference_noise: bool = False,
) -> tuple[FitResult[OdometryMotionModel], dict[str, float]]:
    """The odometry's alphas learned by :meth:`OdometryMotionModel.fit` on nav2's steps
    (:func:`motion_steps`) against ``poses`` (default the log's reference), on the steps that
    end at one of ``scans`` (default all); the second value holds the count of ``steps`` (and
    the reference's own noise with ``reference_noise``)."""
    reference = require_poses(log) if poses is None else np.asarray(poses, dtype=float)
    start, end, motion = motion_steps(log)
    if scans is not None:
        keep = np.isin(end, np.asarray(scans, dtype=int))
        start, end, motion = start[keep], end[keep], motion[keep]
    fit, extra = OdometryMotionModel.fit(reference[start], reference[end], motion, reference_noise)
    return fit, {"steps": len(start), **extra}
