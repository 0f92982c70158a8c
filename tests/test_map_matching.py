"""Map matching ([PR] eq. 6.34): the correlation against NumPy's, 1 for a map matched with
itself, symmetric, the global search, local maps from real scans, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA, shared
from sensormodels.models.map_matching import LocalMap, MapMatchingModel, MapMatchingParams

GRID = sm.OccupancyGrid.from_yaml(DATA / "maps" / "turtlebot3_world.yaml")


def _eq_6_34(m: np.ndarray, loc: np.ndarray) -> float:
    """Eq. 6.34 over paired known values, the long way."""
    mean = (m.sum() + loc.sum()) / (2 * len(m))
    return float(
        np.sum((m - mean) * (loc - mean))
        / np.sqrt(np.sum((m - mean) ** 2) * np.sum((loc - mean) ** 2))
    )


def test_a_map_matched_with_itself_correlates_one_and_elsewhere_less():
    pose = np.array([-0.5, 0.3, 0.4])
    local = LocalMap.cut(GRID, pose, 3.0)
    model = MapMatchingModel(GRID)
    rho, n = model.correlation(local, [pose, pose + np.array([0.6, 0.0, 0.0])])
    assert rho[0] == pytest.approx(1.0, abs=1e-12)
    assert rho[1] < 0.9 and n[0] == np.isfinite(local.probability).sum()
    assert model.log_likelihood(local, pose[None])[0] == pytest.approx(0.0, abs=1e-12)


def test_the_correlation_is_eq_6_34_and_symmetric():
    rng = np.random.default_rng(4)
    a = rng.uniform(0, 1, (30, 40))
    b = np.clip(a + rng.normal(0, 0.3, a.shape), 0, 1)
    b[rng.random(b.shape) < 0.2] = np.nan  # unknown cells of one map
    res = 0.1

    def corr(glob, loc):
        grid = sm.OccupancyGrid.from_probability(np.nan_to_num(glob, nan=0.5), res, (0, 0, 0))
        model = MapMatchingModel(grid)
        model._global = np.ascontiguousarray(glob)  # the unknown cells kept unknown
        lm = LocalMap(loc, res, (0.0, 0.0))
        return model.correlation(lm, [[0.0, 0.0, 0.0]])[0][0]

    both = np.isfinite(a) & np.isfinite(b)
    assert corr(a, b) == pytest.approx(_eq_6_34(a[both], b[both]), abs=1e-12)
    assert corr(a, b) == pytest.approx(corr(b, a), abs=1e-12)


def test_the_global_search_finds_the_pose_a_local_map_was_cut_at():
    pose = np.array([0.6, -0.4, np.radians(35.0)])
    local = LocalMap.cut(GRID, pose, 2.5)
    found, rho = MapMatchingModel(GRID).global_search(local, step=(0.1, 0.1, np.radians(5.0)))
    assert found[:2] == pytest.approx(pose[:2], abs=0.051)
    assert sm.wrap_angle(found[2] - pose[2]) == pytest.approx(0.0, abs=np.radians(2.6))
    assert rho > 0.95


def test_local_maps_from_real_scans_peak_at_the_reference_pose(intel_log):
    grid = sm.build_map(intel_log, resolution=0.1).grid
    k = 400
    scans = intel_log.select(slice(k - 4, k + 1))
    local = LocalMap.from_scans(scans, intel_log.poses[k - 4 : k + 1], 0.1)
    model = MapMatchingModel(grid)
    truth = intel_log.poses[k]
    off = truth + np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.2], [-0.5, 0, 0]])
    score = model.log_likelihood(local, off)
    assert np.argmax(score) == 0


def test_bad_input_is_named():
    with pytest.raises(sm.InvalidArgumentError, match="min_overlap"):
        MapMatchingParams(min_overlap=0.0)
    with pytest.raises(sm.InvalidArgumentError, match="LocalMap"):
        MapMatchingModel(GRID).log_likelihood(np.zeros((3, 3)), [[0.0, 0.0, 0.0]])
    with pytest.raises(sm.ShapeError, match="probability"):
        LocalMap(np.zeros(3), 0.1, (0.0, 0.0))
    empty = LocalMap(np.full((4, 4), np.nan), 0.1, (0.0, 0.0))
    assert MapMatchingModel(GRID).log_likelihood(empty, [[0.0, 0.0, 0.0]])[0] == 0.0
    # Off the map: the floor (eq. 6.34's 0 with floor=0).
    far = LocalMap.cut(GRID, [0.0, 0.0, 0.0], 1.0)
    exact = MapMatchingModel(GRID, MapMatchingParams(floor=0.0))
    assert exact.log_likelihood(far, [[100.0, 100.0, 0.0]])[0] == -np.inf
    assert MapMatchingModel(GRID).log_likelihood(far, [[100.0, 100.0, 0.0]])[0] == np.log(0.01)


def test_the_map_posterior_does_not_overflow_where_hits_pile_up():
    from sensormodels.mapping import posterior

    with np.errstate(over="raise"):
        p = posterior(np.array([2000.0, -2000.0, 0.0, np.log(4.0)], dtype=np.float32))
    assert p == pytest.approx([1.0, 0.0, 0.5, 0.8], abs=1e-7)


def test_map_matching_in_the_filter_finds_the_robot_on_a_real_log():
    # A short global localization on FR079 (small steps between scans): 300 odd scans, the map
    # of the even ones at 0.2 m, local maps of the last 5.
    from sensormodels.evaluation.map_matching import run_map_matching

    log = sm.read_log(shared("carmen", "freiburg-079-corrected.log.gz"))
    odd = log.select(slice(1, 601, 2))
    grid = sm.build_map(log.select(slice(0, None, 2)), resolution=0.2).grid
    motion = sm.OdometryMotionModel(0.1, 0.05, 4.0, 0.05)
    kld = sm.localization.KLDSampling(min_particles=3000)
    info, est = run_map_matching(odd, grid, motion, rng=0, resolution=0.2, tempering=10.0, kld=kld)
    err = np.hypot(*(est[-50:, :2] - odd.poses[-50:, :2]).T)
    assert info["first_within_at_scan"] is not None and np.median(err) < 0.2, info
