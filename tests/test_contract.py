"""The contract suite: one set of properties, run over every model the project has (after manif's
one property suite for all its types). A new model joins by adding a case to one of the lists
below; a property that does not apply to a model says why in the case.

- Measurement models (:data:`MEASUREMENT_MODELS`): ``log_likelihood`` equals the log of the
  product of the per-beam densities it claims, batch equals one pose at a time, ``counts`` says
  what was scored, tempering and ``max_beams`` act the same way, bad input is the project's own
  error naming the argument.
- Densities (:data:`DENSITIES`): integrate to 1, samples pass a KS test against the density,
  ``fit`` recovers the parameters that ``sample`` drew.
- Motion models (:data:`MOTION_MODELS`): samples pass a KS test against the noise the density
  claims, the density is the product of those Gaussians, batch equals one at a time, bad input
  named.
- All of them: the same ``rng`` seed gives bitwise the same result (draws, scores, fits) at 1
  and at 2 threads.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import integrate, stats

import sensormodels as sm


def world() -> sm.OccupancyGrid:
    """40 x 30 cells of 0.1 m: walls round the edge, two blocks, an unknown patch."""
    data = np.zeros((30, 40), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[10:14, 12:15] = 100
    data[20, 28:33] = 100
    data[3:6, 30:35] = -1
    return sm.OccupancyGrid(data, 0.1, (-1.0, 0.5, 0.0))


def free_poses(grid: sm.OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    free = np.argwhere(grid.state == sm.CellState.FREE)
    pick = free[rng.integers(0, len(free), n)]
    x = grid.origin[0] + (pick[:, 1] + 0.5) * grid.resolution
    y = grid.origin[1] + (pick[:, 0] + 0.5) * grid.resolution
    return np.column_stack([x, y, rng.uniform(-np.pi, np.pi, n)])


def scan_in(grid: sm.OccupancyGrid, pose: np.ndarray, rng: np.random.Generator) -> sm.LaserScan:
    """A scan of 45 beams seen from ``pose`` with 2 cm noise, and every REP-117 class."""
    angles = np.linspace(-2.0, 2.0, 45)
    caster = sm.RayCaster(grid, "exact", max_range=6.0)
    z = caster.cast(pose[None], angles)[0] + rng.normal(0, 0.02, angles.size)
    z[[3, 11, 19, 27]] = [np.nan, -np.inf, np.inf, 0.01]
    return sm.LaserScan.from_angles(z, angles, range_min=0.05, range_max=6.0)


# --- measurement models -----------------------------------------------------------------------


@dataclass
class MeasurementCase:
    """A measurement model bound to :func:`world`, with what its log-likelihood claims to be:
    ``per_beam(model, z, poses)`` is the (N, K') matrix of log densities of the parts it
    scores, computed here the long way (ray casting then the density, a field lookup).
    ``measure(grid, pose, rng)`` takes a measurement from a pose (default a laser scan),
    ``empty`` is one with nothing to score, ``bad`` what is not a measurement; ``identifies``
    says whether the pose the measurement was taken from must score best of the scene's poses
    (not for a compass, which sees only the heading, or a bumper off the walls)."""

    name: str
    build: Callable[[sm.OccupancyGrid], Any]
    per_beam: Callable[[Any, Any, np.ndarray], np.ndarray]
    measure: Callable[[sm.OccupancyGrid, np.ndarray, np.random.Generator], Any] | None = None
    empty: Any = None
    identifies: bool = True
    #: For a model whose log-likelihood is not a sum over its parts (map matching's
    #: correlation): the measurement with ``few`` of its parts kept, evenly spread, which
    #: ``max_beams=few`` must score as; ``per_beam`` then gives one column, the whole.
    thin: Callable[[Any, int], Any] | None = None


def beam_per_beam(model: sm.BeamModel, scan: sm.LaserScan, poses: np.ndarray) -> np.ndarray:
    kind = scan.classify()
    keep = (kind == sm.BeamClass.VALID) | (kind == sm.BeamClass.NO_RETURN)
    z = np.where(kind == sm.BeamClass.NO_RETURN, np.inf, scan.ranges)[keep]
    exact = sm.RayCaster(model.caster.grid, "exact", max_range=model.params.max_range)
    return model.params.logpdf(z, exact.cast(poses, scan.angles[keep]))


def incidence_per_beam(model, scan: sm.LaserScan, poses: np.ndarray) -> np.ndarray:
    """The exact caster's z*, each beam's incidence from the model's wall normals (checked on
    a known wall in test_learning), and its bin's density."""
    kind = scan.classify()
    keep = (kind == sm.BeamClass.VALID) | (kind == sm.BeamClass.NO_RETURN)
    z = np.where(kind == sm.BeamClass.NO_RETURN, np.inf, scan.ranges)[keep]
    exact = sm.RayCaster(model.caster.grid, "exact", max_range=6.0)
    z_exp = exact.cast(poses, scan.angles[keep])
    headings = poses[:, 2:3] + scan.angles[keep][None, :]
    origins = np.repeat(poses[:, :2], keep.sum(), axis=0)
    phi = model.normals.incidence(origins, headings.ravel(), z_exp.ravel(), 6.0)
    return model.params.logpdf(
        np.broadcast_to(np.minimum(z, 6.0), z_exp.shape), z_exp, phi.reshape(z_exp.shape)
    )


def field_per_beam(model: sm.LikelihoodFieldModel, scan, poses) -> np.ndarray:
    keep = (scan.classify() == sm.BeamClass.VALID) & (scan.ranges < model.params.max_range)
    points = sm.end_points(scan.ranges[keep], scan.angles[keep], poses)
    cells = np.floor(model.grid.world_to_cell(points.reshape(-1, 2))).astype(int)
    out = np.full(len(cells), model.field.min())  # off the map: max_distance ("far")
    on = model.grid.contains(cells)
    out[on] = model.field[cells[on, 1], cells[on, 0]]
    return out.reshape(len(poses), -1)


def field_law_per_beam(model: sm.LikelihoodFieldModel, scan, poses) -> np.ndarray:
    """The range law the long way: each end point's cell distance (max_distance off the map)
    and the Gaussian of sigma_hit + slope z at it, beside the uniform."""
    p = model.params
    keep = (scan.classify() == sm.BeamClass.VALID) & (scan.ranges < p.max_range)
    points = sm.end_points(scan.ranges[keep], scan.angles[keep], poses)
    cells = np.floor(model.grid.world_to_cell(points.reshape(-1, 2))).astype(int)
    d = np.full(len(cells), p.max_distance)
    on = model.grid.contains(cells)
    d[on] = model.distance[cells[on, 1], cells[on, 0]]
    sigma = np.tile(p.sigma_hit + p.sigma_hit_slope * scan.ranges[keep], len(poses))
    gauss = np.exp(-0.5 * (d / sigma) ** 2) / (sigma * np.sqrt(2 * np.pi))
    return np.log(p.z_hit * gauss + p.z_rand / p.max_range).reshape(len(poses), -1)


RING = sm.SonarRing.uniform(12, radius=0.1, max_range=6.0, min_range=0.05)
SONAR = sm.SonarBeamParams(sm.BeamParams(0.8, 0.1, 0.05, 0.05, 0.05, 0.8, 6.0), np.radians(15))
IR = sm.IrParams(gain=0.04, sigma=0.01, min_range=0.04, max_range=0.8)
IR_MOUNTS = sm.SonarRing.uniform(8, radius=0.1).mounts
COMPASS = sm.CompassParams(kappa=300.0, z_outlier=0.05, offset=0.02)
GPS = sm.GpsParams(sigma=0.05, z_outlier=0.1, outlier_radius=5.0)
FOOTPRINT = sm.Footprint.circular(0.25)


def sonar_scan(grid, pose, rng) -> sm.SonarScan:
    cone = sm.SonarCone(grid, SONAR.opening, 6.0)
    z = cone.cast(pose[None], RING.mounts)[0] + rng.normal(0, 0.02, len(RING))
    z[[2, 7]] = [np.nan, np.inf]
    return sm.SonarScan(z, RING)


def sonar_per_beam(model: sm.SonarBeamModel, scan: sm.SonarScan, poses) -> np.ndarray:
    keep = np.isfinite(scan.ranges) | (scan.ranges == np.inf)
    z_exp = sm.SonarCone(model.cone.grid, SONAR.opening, 6.0).cast(poses, RING.mounts[keep])
    return model.params.mixture.logpdf(scan.ranges[keep], z_exp)


def sonar_field_per_beam(model: sm.SonarLikelihoodFieldModel, scan, poses) -> np.ndarray:
    keep = np.isfinite(scan.ranges) & (scan.ranges >= RING.min_range)
    z, m = scan.ranges[keep], RING.mounts[keep]
    axis = sm.compose(np.repeat(poses, len(m), axis=0), np.tile(m, (len(poses), 1)))
    ends = axis[:, :2] + np.tile(z, len(poses))[:, None] * np.column_stack(
        [np.cos(axis[:, 2]), np.sin(axis[:, 2])]
    )
    cells = np.floor(model.grid.world_to_cell(ends)).astype(int)
    out = np.full(len(cells), model.field.min())
    on = model.grid.contains(cells)
    out[on] = model.field[cells[on, 1], cells[on, 0]]
    return out.reshape(len(poses), -1)


def ir_scan(grid, pose, rng) -> sm.IrScan:
    rays = sm.compose(np.repeat(pose[None], len(IR_MOUNTS), axis=0), IR_MOUNTS)
    d = sm.RayCaster(grid, "exact", max_range=IR.max_range).cast_rays(rays)
    intensity = IR.sample(d, rng)
    intensity[3] = np.nan
    return sm.IrScan(intensity, IR_MOUNTS)


def ir_per_beam(model: sm.IrModel, scan: sm.IrScan, poses) -> np.ndarray:
    keep = np.isfinite(scan.intensity)
    m = IR_MOUNTS[keep]
    rays = sm.compose(np.repeat(poses, len(m), axis=0), np.tile(m, (len(poses), 1)))
    d = sm.RayCaster(model.caster.grid, "exact", max_range=0.8).cast_rays(rays)
    mean = IR.gain / np.clip(d, IR.min_range, IR.max_range) ** 2
    want = stats.norm.logpdf(np.tile(scan.intensity[keep], len(poses)), mean, IR.sigma)
    return want.reshape(len(poses), -1)


def touching(grid, pose) -> np.ndarray:
    """Brute force: each footprint point's cell, one at a time."""
    out = []
    for seg in FOOTPRINT.segments:
        hit = False
        for px, py in seg:
            x, y, _ = sm.compose(pose, [px, py, 0.0])
            i = int(np.floor((x - grid.origin[0]) / grid.resolution))
            j = int(np.floor((y - grid.origin[1]) / grid.resolution))
            on = 0 <= i < grid.state.shape[1] and 0 <= j < grid.state.shape[0]
            hit |= on and grid.state[j, i] == sm.CellState.OCCUPIED
        out.append(hit)
    return np.array(out)


def bumper_reading(grid, pose, rng) -> sm.BumperReading:
    return sm.BumperReading(np.array([True, False]))


def bumper_per_beam(model: sm.BumperModel, reading, poses) -> np.ndarray:
    p = model.params
    rows = []
    for pose in poses:
        t = touching(model.grid, pose)
        on = np.where(t, 1 - p.false_negative, p.false_positive)
        rows.append(np.log(np.where(reading.pressed, on, 1 - on)))
    return np.array(rows)


def compass_reading(grid, pose, rng) -> sm.CompassReading:
    return sm.CompassReading(float(COMPASS.sample(pose[2], rng)))


def compass_per_beam(model, reading, poses) -> np.ndarray:
    x = reading.heading - poses[:, 2] - COMPASS.offset
    p = (1 - COMPASS.z_outlier) * stats.vonmises.pdf(x, COMPASS.kappa) + COMPASS.z_outlier / (
        2 * np.pi
    )
    return np.log(p)[:, None]


def gps_fix(grid, pose, rng) -> sm.GpsFix:
    east, north = pose[:2] + rng.normal(0, GPS.sigma, 2)  # a hit, not an outlier
    return sm.GpsFix(float(east), float(north))


def gps_per_beam(model, fix, poses) -> np.ndarray:
    r = np.hypot(fix.east - poses[:, 0], fix.north - poses[:, 1])
    hit = (1 - GPS.z_outlier) * stats.norm.pdf(fix.east - poses[:, 0], scale=GPS.sigma)
    hit = hit * stats.norm.pdf(fix.north - poses[:, 1], scale=GPS.sigma)
    out = np.where(r <= GPS.outlier_radius, GPS.z_outlier / (np.pi * GPS.outlier_radius**2), 0)
    return np.log(hit + out)[:, None]


LANDMARKS = sm.LandmarkMap.from_arrays(
    [
        [0.0, 1.0],
        [2.5, 3.0],
        [-0.5, 2.5],
        [1.5, 0.8],
        [2.8, 1.2],
        [0.4, 3.2],
        [1.0, 2.0],
        [2.0, 2.6],
    ],
    ids=[10, 11, 12, 13, 14, 15, 16, 17],
    signatures=np.arange(8.0),
)
LANDMARK = sm.LandmarkParams(0.05, 0.02, sigma_signature=0.3)


def landmark_features(grid, pose, rng) -> np.ndarray:
    return LANDMARK.bind(LANDMARKS).sample(pose[None], rng)[0]


def landmark_per_beam(model, features, poses) -> np.ndarray:
    """[PR] eq. 6.40 evaluated the long way, with scipy's normal densities."""
    rows = features[:, 3].astype(int)
    m = LANDMARKS.xy[rows]
    dx, dy = m[None, :, 0] - poses[:, None, 0], m[None, :, 1] - poses[:, None, 1]
    bearing = sm.wrap_angle(features[None, :, 1] - (np.arctan2(dy, dx) - poses[:, None, 2]))
    return (
        stats.norm.logpdf(features[None, :, 0] - np.hypot(dx, dy), scale=LANDMARK.sigma_range)
        + stats.norm.logpdf(bearing, scale=LANDMARK.sigma_bearing)
        + stats.norm.logpdf(features[None, :, 2] - rows, scale=LANDMARK.sigma_signature)
    )


BEACON = sm.LandmarkParams(0.08, kind="range", range_scale=1.05, range_bias=0.1)


def beacon_ranges(grid, pose, rng) -> np.ndarray:
    return BEACON.bind(LANDMARKS).sample(pose[None], rng)[0]


def beacon_per_beam(model, features, poses) -> np.ndarray:
    """The calibrated range factor of eq. 6.40 (1.05 d + 0.1 m), with scipy's normal density."""
    m = LANDMARKS.xy[features[:, 3].astype(int)]
    d = np.hypot(m[None, :, 0] - poses[:, None, 0], m[None, :, 1] - poses[:, None, 1])
    return stats.norm.logpdf(features[None, :, 0], 1.05 * d + 0.1, BEACON.sigma_range)


def local_map(grid, pose, rng) -> sm.LocalMap:
    return sm.LocalMap.cut(grid, pose, 1.5)


def thin_local_map(local: sm.LocalMap, few: int) -> sm.LocalMap:
    """The local map with ``few`` of its known cells kept, evenly spread (row-major order)."""
    rows, cols = np.nonzero(np.isfinite(local.probability))
    keep = np.linspace(0, len(rows) - 1, few).round().astype(int)
    out = np.full(local.probability.shape, np.nan)
    out[rows[keep], cols[keep]] = local.probability[rows[keep], cols[keep]]
    return sm.LocalMap(out, local.resolution, local.origin)


def map_matching_whole(model, local, poses) -> np.ndarray:
    """Eq. 6.34 the long way: each known local cell's centre looked up in the global map."""
    rows, cols = np.nonzero(np.isfinite(local.probability))
    cx = local.origin[0] + (cols + 0.5) * local.resolution
    cy = local.origin[1] + (rows + 0.5) * local.resolution
    lv = local.probability[rows, cols]
    grid = model.grid
    glob = np.where(grid.state == 2, np.nan, grid.probability)
    out = []
    for x, y, t in poses:
        wx, wy = x + np.cos(t) * cx - np.sin(t) * cy, y + np.sin(t) * cx + np.cos(t) * cy
        cell = grid.world_to_cell(np.column_stack([wx, wy]))
        on = grid.contains(cell)
        m = np.full(len(lv), np.nan)
        m[on] = glob[cell[on, 1], cell[on, 0]]
        both = np.isfinite(m)
        a, b = m[both], lv[both]
        mean = (a.sum() + b.sum()) / (2 * len(a))
        var = np.sum((a - mean) ** 2) * np.sum((b - mean) ** 2)
        rho = np.sum((a - mean) * (b - mean)) / np.sqrt(var) if var > 0 else 0.0
        floor = model.params.floor  # eq. 6.34's max(rho, 0), raised to the model's floor
        out.append(np.log(max(rho, floor)) if both.sum() >= 0.5 * len(lv) else np.log(floor))
    return np.array(out)[:, None]


BEAM = sm.BeamParams(0.75, 0.1, 0.05, 0.1, sigma_hit=0.05, lambda_short=0.8, max_range=6.0)
BEAM_LAW = dataclasses.replace(BEAM, sigma_hit=0.03, sigma_hit_slope=0.01)
INCIDENCE = sm.IncidenceParams(
    (0.0, 0.5, 1.0, np.pi / 2),
    (BEAM, BEAM_LAW, dataclasses.replace(BEAM, sigma_hit=0.1, z_hit=0.65, z_rand=0.2)),
    dataclasses.replace(BEAM, sigma_hit=0.2),
)
FIELD = sm.LikelihoodFieldParams(0.85, 0.15, 0.08, 6.0, max_distance=1.0)
FIELD_LAW = dataclasses.replace(FIELD, sigma_hit=0.04, sigma_hit_slope=0.02)

#: Every measurement model of the project. Add new ones here.
MEASUREMENT_MODELS = [
    MeasurementCase(
        "beam, exact caster",
        lambda g: sm.BeamModel(BEAM, sm.RayCaster(g, "exact", max_range=6.0)),
        beam_per_beam,
    ),
    MeasurementCase(
        "beam, marching caster",
        lambda g: sm.BeamModel(BEAM, sm.RayCaster(g, "marching", max_range=6.0)),
        beam_per_beam,
    ),
    MeasurementCase(
        "beam, range law",
        lambda g: sm.BeamModel(BEAM_LAW, sm.RayCaster(g, "exact", max_range=6.0)),
        beam_per_beam,
    ),
    MeasurementCase("beam per incidence bin", lambda g: INCIDENCE.bind(g), incidence_per_beam),
    MeasurementCase(
        "likelihood field", lambda g: sm.LikelihoodFieldModel(g, FIELD), field_per_beam
    ),
    MeasurementCase(
        "likelihood field, range law",
        lambda g: sm.LikelihoodFieldModel(g, FIELD_LAW),
        field_law_per_beam,
    ),
    MeasurementCase(
        "sonar beam, exact cone",
        lambda g: SONAR.bind(g),
        sonar_per_beam,
        sonar_scan,
        sm.SonarScan(np.full(len(RING), np.nan), RING),
    ),
    MeasurementCase(
        "sonar likelihood field",
        lambda g: sm.SonarLikelihoodFieldModel(g, FIELD),
        sonar_field_per_beam,
        sonar_scan,
        sm.SonarScan(np.full(len(RING), np.nan), RING),
    ),
    MeasurementCase(
        "IR intensity",
        lambda g: sm.IrModel(g, IR),
        ir_per_beam,
        ir_scan,
        sm.IrScan(np.full(8, np.nan), IR_MOUNTS),
        identifies=False,  # 0.8 m of range: most poses of the scene see nothing
    ),
    MeasurementCase(
        "bumper",
        lambda g: sm.BumperModel(g, FOOTPRINT, sm.BumperParams(0.01, 0.05)),
        bumper_per_beam,
        bumper_reading,
        None,  # a bumper always reads every segment
        identifies=False,
    ),
    MeasurementCase(
        "compass",
        lambda g: sm.CompassModel(COMPASS),
        compass_per_beam,
        compass_reading,
        sm.CompassReading(np.nan),
        identifies=False,  # it sees the heading only
    ),
    MeasurementCase(
        "GPS", lambda g: sm.GpsModel(GPS), gps_per_beam, gps_fix, sm.GpsFix(np.nan, np.nan)
    ),
    MeasurementCase(
        "landmarks, range-bearing-signature",
        lambda g: LANDMARK.bind(LANDMARKS),
        landmark_per_beam,
        landmark_features,
        np.zeros((0, 4)),
    ),
    MeasurementCase(
        "landmarks, calibrated range-only beacons",
        lambda g: BEACON.bind(LANDMARKS),
        beacon_per_beam,
        beacon_ranges,
        np.zeros((0, 4)),
        identifies=False,  # ranges say nothing of the heading
    ),
    MeasurementCase(
        "map matching",
        lambda g: sm.MapMatchingModel(g),
        map_matching_whole,
        local_map,
        sm.LocalMap(np.full((3, 3), np.nan), 0.05, (0.0, 0.0)),
        thin=thin_local_map,
    ),
]
IDS = [c.name for c in MEASUREMENT_MODELS]


@pytest.fixture(scope="module")
def scene():
    """The world, 25 free poses and 5 poses 0.2 m from its walls (a bumper's contacts)."""
    rng = np.random.default_rng(11)
    grid = world()
    near = np.column_stack([np.full(5, -0.7), np.linspace(1.0, 2.6, 5), rng.uniform(-3, 3, 5)])
    return grid, np.vstack([free_poses(grid, 25, rng), near]), rng


def measured(case: MeasurementCase, scene) -> tuple[Any, np.ndarray, Any]:
    """The case's model, the scene's poses and a measurement taken from the first."""
    grid, poses, _ = scene
    measure = case.measure or scan_in
    return case.build(grid), poses, measure(grid, poses[0], np.random.default_rng(5))


@pytest.mark.parametrize("case", MEASUREMENT_MODELS, ids=IDS)
def test_log_likelihood_is_the_product_of_the_beam_densities_it_claims(case, scene):
    model, poses, scan = measured(case, scene)
    assert isinstance(model, sm.SensorModel)
    got = model.log_likelihood(scan, poses)
    want = case.per_beam(model, scan, poses)
    np.testing.assert_allclose(got, want.sum(axis=1), rtol=1e-5, atol=1e-6)
    if case.thin is None:
        assert model.counts(scan)["scored"] == want.shape[1]
    if case.identifies:  # the pose the scan was taken from explains it best
        assert np.argmax(got) == 0


@pytest.mark.parametrize("case", MEASUREMENT_MODELS, ids=IDS)
def test_batch_equals_one_at_a_time_and_the_shared_options(case, scene):
    model, poses, scan = measured(case, scene)
    batch = model.log_likelihood(scan, poses)
    single = [model.log_likelihood(scan, p[None])[0] for p in poses]
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_allclose(model.log_likelihood(scan, poses, tempering=0.3), 0.3 * batch)
    # max_beams keeps that many of the scored beams, evenly spread, and counts the rest.
    total = model.counts(scan)["scored"]
    few = max(1, min(7, total - 1))
    counts = model.counts(scan, max_beams=few)
    assert counts["scored"] == few and counts["max_beams"] == total - few
    kept = model.log_likelihood(scan, poses, max_beams=few)
    if case.thin is not None:
        want = case.per_beam(model, case.thin(scan, few), poses)
        np.testing.assert_allclose(kept, want.sum(axis=1), rtol=1e-5, atol=1e-6)
    else:
        want = case.per_beam(model, scan, poses)
        spread = np.linspace(0, want.shape[1] - 1, few).round().astype(int)
        np.testing.assert_allclose(kept, want[:, spread].sum(axis=1), rtol=1e-5, atol=1e-6)
    # A mounting pose is the same as moving the robot by it.
    mount = np.array([0.1, -0.05, 0.2])
    moved = model.log_likelihood(scan, sm.compose(poses, mount))
    np.testing.assert_allclose(model.log_likelihood(scan, poses, sensor_pose=mount), moved)


@pytest.mark.parametrize("case", MEASUREMENT_MODELS, ids=IDS)
def test_bad_input_is_the_projects_own_error_naming_the_argument(case, scene):
    model, poses, scan = measured(case, scene)
    cases = [
        ((scan, poses[:, :2]), {}, "poses"),
        ((np.ones(3), poses), {}, "scan|measurement"),
        ((scan, poses), {"tempering": -1.0}, "tempering"),
        ((scan, poses), {"max_beams": 0}, "max_beams"),
        ((scan, poses), {"max_beams": 2.5}, "max_beams"),  # a count: not truncated
        ((scan, poses), {"sensor_pose": [0.0, np.nan, 0.0]}, "sensor_pose"),
    ]
    for args, kwargs, name in cases:
        with pytest.raises(sm.SensorModelsError, match=name):
            model.log_likelihood(*args, **kwargs)
    with pytest.raises(sm.ShapeError, match="ranges"):
        sm.LaserScan.from_angles(np.ones(3), np.zeros(4), range_min=0.0, range_max=6.0)
    # Documented, not errors: a non-finite pose scores NaN (a particle filter drops it), and a
    # scan with nothing to score scores 0 (the log of an empty product).
    bad = poses[:3].copy()
    bad[1, 2] = np.nan
    got = model.log_likelihood(scan, bad)
    assert np.isnan(got[1]) and np.isfinite(got[[0, 2]]).all()
    empty = case.empty if case.measure else None
    if case.measure is None:
        empty = sm.LaserScan.from_angles(np.zeros(0), np.zeros(0), range_min=0.05, range_max=6.0)
    if empty is None:
        return  # the measurement always has parts to score (a bumper's segments)
    np.testing.assert_array_equal(model.log_likelihood(empty, poses[:2]), [0.0, 0.0])
    assert model.counts(empty)["scored"] == 0


# --- densities ----------------------------------------------------------------------------------


@dataclass
class DensityCase:
    """A density of readings and how to check it: ``total(params)`` its integral over the
    readings (None: not a density, with ``why``), ``draw(params, n, rng)`` samples with their
    conditioning values, ``cdf`` for the KS test, ``refit`` the parameters fitted to samples."""

    name: str
    params: Any
    draw: Callable[[Any, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]
    refit: Callable[[np.ndarray, np.ndarray, Any], Any]
    compare: tuple[str, ...]
    total: Callable[[Any, float], float] | None = None
    cdf: Callable[[Any, np.ndarray, float], np.ndarray] | None = None
    why: str = ""
    tolerance: dict[str, float] = field(default_factory=dict)
    conditions: tuple[float, ...] | None = None
    """Conditioning values to check at (default: the beam model's expected ranges)."""


def beam_total(p: sm.BeamParams, z_exp: float) -> float:
    inside, _ = integrate.quad(
        lambda z: float(p.pdf([z], z_exp)[0]), 0, p.max_range, points=[z_exp], limit=400
    )
    return inside if p.z_small is not None else inside + p.z_max


def beam_cdf(p: sm.BeamParams, z: np.ndarray, z_exp: float) -> np.ndarray:
    grid = np.linspace(0.0, p.max_range, 200_001)
    pdf = p.pdf(grid, z_exp)
    cum = np.concatenate([[0.0], np.cumsum((pdf[1:] + pdf[:-1]) / 2 * np.diff(grid))])
    return np.interp(np.minimum(z, p.max_range), grid, cum / cum[-1])


def beam_draw(p: sm.BeamParams, n: int, rng: np.random.Generator):
    z_exp = rng.uniform(0.5, p.max_range - 0.5, n)
    return p.sample(z_exp, rng), z_exp


def field_draw(p: sm.LikelihoodFieldParams, n: int, rng: np.random.Generator):
    """End-point distances of [PR] Table 6.3's mixture: a half-normal of sigma_hit truncated at
    max_distance with weight z_hit, uniform on [0, max_distance] with weight z_rand."""
    hit = np.abs(rng.normal(0, p.sigma_hit, 3 * n))
    hit = hit[hit < p.max_distance][:n]
    rand = rng.uniform(0, p.max_distance, n)
    d = np.where(rng.uniform(size=n) < p.z_hit, hit, rand)
    return d, np.zeros(n)


def compass_draw(p: sm.CompassParams, n: int, rng: np.random.Generator):
    heading = rng.uniform(-np.pi, np.pi, n)
    return p.sample(heading, rng), heading


def compass_total(p: sm.CompassParams, heading: float) -> float:
    lo = heading + p.offset - np.pi
    f = lambda x: float(np.exp(p.logpdf(x, heading)))  # noqa: E731
    return integrate.quad(f, lo, lo + 2 * np.pi, points=[heading + p.offset], limit=400)[0]


def compass_cdf(p: sm.CompassParams, phi: np.ndarray, heading: float) -> np.ndarray:
    grid = np.linspace(-np.pi, np.pi, 200_001)
    pdf = np.exp(p.logpdf(grid, heading))
    cum = np.concatenate([[0.0], np.cumsum((pdf[1:] + pdf[:-1]) / 2 * np.diff(grid))])
    return np.interp(phi, grid, cum / cum[-1])


def field_law_draw(p: sm.LikelihoodFieldParams, n: int, rng: np.random.Generator):
    """The range law's distances: each reading's half-normal of sigma_hit + slope z."""
    z = rng.uniform(0.3, p.max_range - 0.3, n)
    sigma = p.sigma_hit + p.sigma_hit_slope * z
    hit = np.abs(rng.normal(0, 1, n)) * sigma
    while (far := hit >= p.max_distance).any():  # truncated at max_distance
        hit[far] = np.abs(rng.normal(0, 1, int(far.sum()))) * sigma[far]
    rand = rng.uniform(0, p.max_distance, n)
    return np.where(rng.uniform(size=n) < p.z_hit, hit, rand), z


def ir_draw(p: sm.IrParams, n: int, rng: np.random.Generator):
    d = rng.uniform(p.min_range, p.max_range, n)
    return p.sample(d, rng), d


def ir_total(p: sm.IrParams, d: float) -> float:
    f = lambda i: float(np.exp(p.logpdf(i, d)))  # noqa: E731
    mean = float(p.intensity(d))
    return integrate.quad(f, mean - 40 * p.sigma, mean + 40 * p.sigma, points=[mean])[0]


def ir_cdf(p: sm.IrParams, i: np.ndarray, d: float) -> np.ndarray:
    return stats.norm.cdf(i, float(p.intensity(d)), p.sigma)


#: Every density the project fits. Add new ones here.
DENSITIES = [
    DensityCase(
        "beam p(z | z*), narrow uniform at max range",
        BEAM,
        beam_draw,
        lambda z, e, p: sm.BeamParams.fit(z, e, p.max_range).params,
        ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short"),
        total=beam_total,
        cdf=beam_cdf,
        tolerance={"lambda_short": 0.1},
    ),
    DensityCase(
        "beam p(z | z*), range law",
        BEAM_LAW,
        beam_draw,
        lambda z, e, p: sm.BeamParams.fit(z, e, p.max_range, sigma_law="linear").params,
        ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short", "sigma_hit_slope"),
        total=beam_total,
        cdf=beam_cdf,
        tolerance={"lambda_short": 0.1},
    ),
    DensityCase(
        "beam p(z | z*), point mass at max range",
        sm.BeamParams(0.7, 0.15, 0.05, 0.1, 0.1, 0.5, 10.0, z_small=None),
        beam_draw,
        lambda z, e, p: sm.BeamParams.fit(z, e, p.max_range, z_small=None).params,
        ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short"),
        total=beam_total,
        why="the point mass makes the CDF discontinuous at max_range: no KS test",
        tolerance={"lambda_short": 0.1},
    ),
    DensityCase(
        "likelihood field end-point distances",
        FIELD,
        field_draw,
        lambda d, _e, p: sm.LikelihoodFieldParams.fit(d, p.max_range, p.max_distance).params,
        ("z_hit", "z_rand", "sigma_hit"),
        why="[PR] Table 6.3 is not a density of the reading (it says so); its fit is of the "
        "distances' mixture, which the library does not sample",
    ),
    DensityCase(
        "likelihood field end-point distances, range law",
        FIELD_LAW,
        field_law_draw,
        lambda d, z, p: (
            sm.LikelihoodFieldParams.fit(
                d, p.max_range, p.max_distance, ranges=z, sigma_law="linear"
            ).params
        ),
        ("z_hit", "z_rand", "sigma_hit", "sigma_hit_slope"),
        why="as the constant field: the mixture of the distances is fitted, not sampled",
    ),
    DensityCase(
        "compass heading, von Mises with outliers",
        COMPASS,
        compass_draw,
        lambda z, e, p: sm.CompassParams.fit(z, e).params,
        ("kappa", "z_outlier", "offset"),
        total=compass_total,
        cdf=compass_cdf,
        conditions=(0.3, 2.0, -2.5),
    ),
    DensityCase(
        "IR intensity, g / d^2 with Gaussian noise",
        IR,
        ir_draw,
        lambda z, e, p: sm.IrParams.fit(z, e, p.min_range, p.max_range).params,
        ("gain", "sigma"),
        total=ir_total,
        cdf=ir_cdf,
        conditions=(0.1, 0.3, 0.6),
    ),
]
DENSITY_IDS = [c.name for c in DENSITIES]


@pytest.mark.parametrize("case", DENSITIES, ids=DENSITY_IDS)
def test_densities_integrate_to_one(case):
    if case.total is None:
        pytest.skip(case.why)
    for z_exp in case.conditions or (0.3, 2.0, case.params.max_range - 0.2):
        assert case.total(case.params, z_exp) == pytest.approx(1.0, abs=2e-4)


@pytest.mark.parametrize("case", DENSITIES, ids=DENSITY_IDS)
def test_samples_pass_a_ks_test_against_the_density(case):
    if case.cdf is None:
        pytest.skip(case.why)
    rng = np.random.default_rng(3)
    for z_exp in case.conditions or (1.0, 4.0):
        z = case.params.sample(np.full(20_000, z_exp), rng)
        assert stats.kstest(z, lambda v, e=z_exp: case.cdf(case.params, v, e)).pvalue > 1e-3


@pytest.mark.parametrize("case", DENSITIES, ids=DENSITY_IDS)
def test_fit_recovers_the_parameters_that_sample_drew(case):
    rng = np.random.default_rng(8)
    z, z_exp = case.draw(case.params, 200_000, rng)
    fitted = case.refit(z, z_exp, case.params)
    for name in case.compare:
        want = getattr(case.params, name)
        assert getattr(fitted, name) == pytest.approx(want, rel=case.tolerance.get(name, 0.03)), (
            name
        )


# --- motion models ------------------------------------------------------------------------------


@dataclass
class MotionCase:
    """A motion model, one step ``u`` of what it takes, and ``noise(before, after)``: the
    hidden Gaussian errors of each sampled pose and their standard deviations (the parts whose
    product the density claims to be)."""

    name: str
    model: Any
    u: np.ndarray
    noise: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    first: str = "alpha1"
    """The name of the model's first parameter (refused when negative)."""


ODOMETRY_STEP = np.array([1.0, 0.2, 0.3])
VELOCITY_STEP = np.array([1.0, 0.4, 0.5])


def odometry_noise(before, after, u=ODOMETRY_STEP, a=(0.05, 0.02, 0.02, 0.01)):
    """(rot1, trans, rot2) errors: a translation 7 sd long never runs backwards."""

    def parts(p, q):
        d = q[:, :2] - p[:, :2]
        r1 = sm.wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - p[:, 2])
        return np.column_stack([r1, np.hypot(*d.T), sm.wrap_angle(q[:, 2] - p[:, 2] - r1)])

    want = parts(np.zeros((1, 3)), u[None])[0]
    r1, t, r2 = want
    sd = np.sqrt(
        [
            a[0] * r1**2 + a[1] * t**2,
            a[2] * t**2 + a[3] * (r1**2 + r2**2),
            a[0] * r2**2 + a[1] * t**2,
        ]
    )
    error = parts(before, after) - want
    error[:, [0, 2]] = sm.wrap_angle(error[:, [0, 2]])
    return error, sd


VELOCITY = (0.05, 0.02, 0.03, 0.08, 0.01, 0.02)


def velocity_noise(before, after, u=VELOCITY_STEP, a=VELOCITY):
    v, w, dt = u
    executed = sm.VelocityMotionModel.controls(before, after, dt)
    sd = np.sqrt([a[0] * v**2 + a[1] * w**2, a[2] * v**2 + a[3] * w**2, a[4] * v**2 + a[5] * w**2])
    return executed - [v, w, 0.0], sd


ENCODERS = sm.WheelEncoderModel(2048, 0.05, 0.3, slip=0.03, floor=0.002)
TICKS = np.array([3000.0, 3500.0])


def encoder_noise(before, after, m=ENCODERS, u=TICKS):
    """Each wheel's slip, from the arc through both poses: turn from the headings, arc length
    from the chord (the long way, not the model's inverse)."""
    rel = sm.relative(before, after)
    turn = rel[:, 2]
    chord = np.hypot(rel[:, 0], rel[:, 1])
    s = chord * (turn / 2) / np.sin(turn / 2)
    travel = 2 * np.pi * m.wheel_radius * u / m.ticks_per_revolution
    wheels = np.column_stack([s - m.wheel_base * turn / 2, s + m.wheel_base * turn / 2])
    return wheels - travel, m.slip * np.abs(travel) + m.floor


#: Every motion model of the project. Add new ones here.
MOTION_MODELS = [
    MotionCase(
        "odometry",
        sm.OdometryMotionModel(0.05, 0.02, 0.02, 0.01),
        ODOMETRY_STEP,
        odometry_noise,
    ),
    MotionCase("velocity", sm.VelocityMotionModel(*VELOCITY), VELOCITY_STEP, velocity_noise),
    MotionCase("wheel encoders", ENCODERS, TICKS, encoder_noise, "ticks_per_revolution"),
]
MOTION_IDS = [c.name for c in MOTION_MODELS]


def density_of(case: MotionCase, before, after) -> np.ndarray:
    if isinstance(case.model, sm.VelocityMotionModel):
        return case.model.logpdf(before, after, tuple(case.u[:2]), case.u[2])
    return case.model.logpdf(before, after, case.u)


@pytest.mark.parametrize("case", MOTION_MODELS, ids=MOTION_IDS)
def test_motion_samples_follow_the_density_they_claim(case):
    start = np.tile([1.0, -2.0, 0.4], (40_000, 1))
    moved = case.model.propagate(start, case.u, np.random.default_rng(4))
    error, sd = case.noise(start, moved)
    for k in range(error.shape[1]):
        assert stats.kstest(error[:, k], "norm", args=(0, sd[k])).pvalue > 1e-3
    want = stats.norm.logpdf(error, scale=sd).sum(axis=1)
    np.testing.assert_allclose(density_of(case, start, moved), want, rtol=1e-9, atol=1e-9)
    # Batch equals one at a time.
    single = [density_of(case, start[:1], moved[k : k + 1])[0] for k in range(5)]
    np.testing.assert_array_equal(density_of(case, start[:5], moved[:5]), single)


@pytest.mark.parametrize("case", MOTION_MODELS, ids=MOTION_IDS)
def test_motion_bad_input_is_named(case):
    start = np.zeros((4, 3))
    with pytest.raises(sm.SensorModelsError, match="poses"):
        case.model.propagate(start[:, :2], case.u, 0)
    nan = start.copy()
    nan[2, 1] = np.nan
    with pytest.raises(sm.SensorModelsError, match="poses"):
        case.model.propagate(nan, case.u, 0)
    with pytest.raises(sm.SensorModelsError, match="after"):
        density_of(case, start, start[:3])
    with pytest.raises(sm.SensorModelsError, match=case.first):
        type(case.model)(-1.0)


# --- the same seed at 1 and 2 threads -------------------------------------------------------------


def fingerprint() -> str:
    """A hash of every model's seeded draws, scores and fits (run at each thread count)."""
    rng = np.random.default_rng(21)
    grid = world()
    poses = free_poses(grid, 3000, rng)
    scan = scan_in(grid, poses[0], rng)
    digest = hashlib.sha256()
    for case in MEASUREMENT_MODELS:
        z = case.measure(grid, poses[0], np.random.default_rng(5)) if case.measure else scan
        digest.update(case.build(grid).log_likelihood(z, poses).tobytes())
    for density in DENSITIES:
        if hasattr(density.params, "sample"):
            digest.update(density.params.sample(np.full(5000, 2.0), rng=5).tobytes())
    for motion in MOTION_MODELS:
        digest.update(motion.model.propagate(poses, motion.u, 9).tobytes())
    for density in DENSITIES:
        z, z_exp = density.draw(density.params, 100_000, np.random.default_rng(4))
        fitted = density.refit(z, z_exp, density.params)
        digest.update(np.array([getattr(fitted, k) for k in density.compare]).tobytes())
    return digest.hexdigest()


def test_same_seed_same_result_at_one_and_two_threads():
    here = Path(__file__).parent
    code = "import test_contract, json; print(json.dumps(test_contract.fingerprint()))"
    results = []
    for threads in ("1", "2"):
        env = os.environ | {"RAYON_NUM_THREADS": threads}
        out = subprocess.run(
            [sys.executable, "-c", code], cwd=here, env=env, capture_output=True, text=True
        )
        assert out.returncode == 0, out.stderr
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    assert results[0] == results[1]
    assert results[0] == fingerprint()
