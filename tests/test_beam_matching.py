"""The beam model's maximum-likelihood matcher: exact on a noise-free scan, efficient under
noise (its spread over many scans at the Cramér-Rao bound), robust to the mixture's outliers,
and bad arguments named."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from sensormodels.beam_matching import BeamMatcher
from sensormodels.cramer_rao import pose_bound

TRUTH = np.array([2.7, 1.9, 0.35])


def room() -> sm.OccupancyGrid:
    """8 m x 5 m inside walls one 0.05 m cell thick, with a 1 m x 0.5 m pillar: walls that fix
    the pose and corners the expected ranges jump at."""
    data = np.zeros((100, 160), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[60:70, 100:120] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def scan_of(z: np.ndarray, angles: np.ndarray) -> sm.LaserScan:
    return sm.LaserScan.from_angles(z, angles, range_min=0.0, range_max=20.0)


ANGLES = np.linspace(-np.pi, np.pi, 90, endpoint=False)


def test_a_noise_free_scan_gives_its_pose_back():
    params = sm.BeamParams(1.0, 0.0, 0.0, 0.0, sigma_hit=0.01, lambda_short=1.0, max_range=20.0)
    matcher = BeamMatcher(room(), params, caster="exact")
    z = matcher.caster.cast([TRUTH], ANGLES)[0]
    found = matcher.match(scan_of(z, ANGLES), TRUTH + np.array([0.03, -0.03, np.radians(1.0)]))
    np.testing.assert_allclose(found.pose, TRUTH, atol=1e-6)
    # The field's refinement alone stays off: it measures to the cells' centres.
    assert np.hypot(*(matcher.search.match(scan_of(z, ANGLES), TRUTH).pose - TRUTH)[:2]) > 5e-3


@pytest.mark.parametrize(
    "weights",
    [(1.0, 0.0, 0.0, 0.0), (0.8, 0.1, 0.03, 0.07)],
    ids=["gaussian", "with short, max and random readings"],
)
def test_its_spread_over_many_scans_is_the_bound(weights):
    # The maximum-likelihood estimator is efficient: its covariance approaches the Cramér-Rao
    # bound, the outliers' dilution included.
    params = sm.BeamParams(*weights, sigma_hit=0.03, lambda_short=0.5, max_range=20.0)
    matcher = BeamMatcher(room(), params, caster="exact")
    bound = pose_bound(matcher.caster, params, TRUTH, ANGLES)
    expected = matcher.caster.cast([TRUTH], ANGLES)[0]
    rng = np.random.default_rng(3)
    poses = []
    for _ in range(120):
        scan = scan_of(params.sample(expected, rng), ANGLES)
        poses.append(matcher.match(scan, TRUTH + np.array([0.04, 0.04, np.radians(2.0)])).pose)
    sample = np.cov(np.array(poses).T)
    np.testing.assert_allclose(np.diag(sample), np.diag(bound), rtol=0.35)


def test_bad_arguments_are_named():
    params = sm.BeamParams(1.0, 0.0, 0.0, 0.0, sigma_hit=0.01, lambda_short=1.0, max_range=20.0)
    with pytest.raises(sm.InvalidArgumentError, match="params: expected BeamParams"):
        BeamMatcher(room(), {"sigma_hit": 0.01}, caster="exact")
    with pytest.raises(sm.InvalidArgumentError, match="caster: 'cddt'"):
        BeamMatcher(room(), params, caster="cddt")
    matcher = BeamMatcher(room(), params)
    with pytest.raises(sm.InvalidArgumentError, match="scan: expected a LaserScan"):
        matcher.refine(np.ones(3), TRUTH)
    with pytest.raises(sm.InvalidArgumentError, match="guess"):
        matcher.refine(scan_of(np.ones(90), ANGLES), [1.0, 2.0])
    # From inside a wall every beam expects 0: no climb, a named error.
    with pytest.raises(sm.InvalidArgumentError, match="fewer than 3 valid readings"):
        matcher.refine(scan_of(np.ones(90), ANGLES), [0.02, 0.02, 0.0])
