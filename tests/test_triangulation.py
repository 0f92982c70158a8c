"""Triangulation: exact on noise-free data, covariance against Monte Carlo, degenerate geometry
reported."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from sensormodels.models.landmark import predict
from sensormodels.triangulation import circle_of_poses, resect, trilaterate

LANDMARKS = np.array([[0.0, 5.0], [6.0, 1.0], [-3.0, -4.0], [4.0, -3.0], [-5.0, 2.0]])
POSE = np.array([0.5, 0.3, 0.4])


def seen(pose=POSE, k=5):
    d = LANDMARKS[:k] - pose[:2]
    return sm.wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[2]), np.hypot(*d.T)


@pytest.mark.parametrize("k", [3, 4, 5])
def test_noise_free_fixes_are_exact(k):
    phi, r = seen(k=k)
    fix = resect(LANDMARKS[:k], phi)
    assert fix.degenerate is None
    np.testing.assert_allclose(fix.estimate, POSE, atol=1e-9)
    np.testing.assert_allclose(trilaterate(LANDMARKS[:k], r).estimate, POSE[:2], atol=1e-9)
    two = trilaterate(LANDMARKS[:2], r[:2])
    assert min(np.hypot(*(two.candidates - POSE[:2]).T)) < 1e-9 and len(two.candidates) == 2


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(0)
    phi, r = seen()
    poses = np.array(
        [resect(LANDMARKS, phi + rng.normal(0, 0.01, 5), 0.01).estimate for _ in range(1500)]
    )
    want = resect(LANDMARKS, phi, 0.01).covariance
    got = np.cov(poses.T)
    np.testing.assert_allclose(np.sqrt(np.diag(got)), np.sqrt(np.diag(want)), rtol=0.1)
    points = np.array(
        [trilaterate(LANDMARKS, r + rng.normal(0, 0.05, 5), 0.05).estimate for _ in range(1500)]
    )
    want = trilaterate(LANDMARKS, r, 0.05).covariance
    np.testing.assert_allclose(np.sqrt(np.diag(np.cov(points.T))), np.sqrt(np.diag(want)), rtol=0.1)


def test_degenerate_geometry_is_reported():
    # The robot on the circle through the three landmarks: every point of it sees the same
    # angles between them (the inscribed angle theorem), so the bearings do not fix the pose.
    angle = np.array([0.3, 2.0, 4.0])
    on_circle = np.column_stack([2 * np.cos(angle), 2 * np.sin(angle)])
    pose = np.array([2 * np.cos(5.5), 2 * np.sin(5.5), 0.1])
    d = on_circle - pose[:2]
    phi = np.arctan2(d[:, 1], d[:, 0]) - pose[2]
    assert resect(on_circle, phi).degenerate is not None
    # Collinear landmarks: trilateration cannot tell the position from its mirror image.
    line = np.array([[0.0, 0.0], [2.0, 0.0], [5.0, 0.0]])
    r = np.hypot(*(line - [1.0, 2.0]).T)
    fix = trilaterate(line, r)
    assert fix.degenerate is not None
    assert min(np.hypot(*(fix.candidates - [1.0, -2.0]).T)) < 1e-6
    assert trilaterate(LANDMARKS[:2], [0.1, 0.1]).degenerate == "the circles do not meet"


def test_the_circle_of_poses_sees_the_landmark_at_its_range_and_bearing():
    poses = circle_of_poses([1.0, 2.0], 3.0, 0.4, 36)
    lm = sm.LandmarkMap.from_arrays([[1.0, 2.0]])
    r, phi = predict(lm, poses, np.zeros(36, dtype=int))
    np.testing.assert_allclose(r, 3.0, atol=1e-12)
    np.testing.assert_allclose(sm.wrap_angle(phi - 0.4), 0.0, atol=1e-12)


def test_bad_input_is_named():
    with pytest.raises(sm.InvalidArgumentError, match="bearings"):
        resect(LANDMARKS[:2], [0.1, 0.2])
    with pytest.raises(sm.ShapeError, match="ranges"):
        trilaterate(LANDMARKS, [1.0, 2.0])
    with pytest.raises(sm.InvalidArgumentError, match="sigma_bearing"):
        resect(LANDMARKS[:3], seen(k=3)[0], 0.0)
    with pytest.raises(sm.InvalidArgumentError, match="ranges"):
        trilaterate(LANDMARKS[:3], [1.0, np.nan, 2.0])
