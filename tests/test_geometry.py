"""Poses and beam end points, against an independent formula in complex numbers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import sensormodels as sm

finite = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)


def pose_arrays(n: int) -> st.SearchStrategy[np.ndarray]:
    return arrays(np.float64, (n, 3), elements=finite)


def end_point_complex(pose, mount, d, a):
    """Independent formula: points as complex numbers, rotations as e^{i theta}."""
    robot = pose[0] + 1j * pose[1]
    sensor = robot + np.exp(1j * pose[2]) * (mount[0] + 1j * mount[1])
    heading = pose[2] + mount[2]
    return sensor + d * np.exp(1j * (heading + a))


@settings(max_examples=200, deadline=None)
@given(
    poses=st.integers(1, 5).flatmap(pose_arrays),
    mount=st.tuples(st.floats(-1, 1), st.floats(-1, 1), angle),
    k=st.integers(1, 8),
    seed=st.integers(0, 2**32 - 1),
)
def test_end_points_match_independent_formula(poses, mount, k, seed):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, k)
    ranges = rng.uniform(0, 30, (poses.shape[0], k))
    got = sm.end_points(ranges, angles, poses, sensor_pose=mount)
    for n in range(poses.shape[0]):
        want = end_point_complex(poses[n], mount, ranges[n], angles)
        np.testing.assert_allclose(got[n, :, 0], want.real, atol=1e-9)
        np.testing.assert_allclose(got[n, :, 1], want.imag, atol=1e-9)


def test_seed_slide_rotation_is_the_transpose():
    # Robot at the origin facing +y (theta = pi/2), a beam straight ahead of 1 m ends at (0, 1).
    # The slide's [[cos, sin], [-sin, cos]] would put it at (0, -1).
    got = sm.end_points([1.0], [0.0], [0.0, 0.0, np.pi / 2])[0, 0]
    np.testing.assert_allclose(got, [0.0, 1.0], atol=1e-12)


def test_one_scan_for_all_poses_and_frames():
    angles = np.array([0.0, np.pi / 2])
    poses = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, np.pi]])
    mount = [0.5, 0.0, 0.0]
    world = sm.end_points([1.0, 2.0], angles, poses, mount)
    assert world.shape == (2, 2, 2)
    np.testing.assert_allclose(world[0], [[2.5, 2.0], [1.5, 4.0]], atol=1e-12)
    np.testing.assert_allclose(world[1], [[-1.5, 0.0], [-0.5, -2.0]], atol=1e-12)
    sensor = sm.end_points([1.0, 2.0], angles, poses, mount, frame="sensor")
    np.testing.assert_allclose(sensor[1], [[1.0, 0.0], [0.0, 2.0]], atol=1e-12)
    robot = sm.end_points([1.0, 2.0], angles, poses, mount, frame="robot")
    np.testing.assert_allclose(robot[0], [[1.5, 0.0], [0.5, 2.0]], atol=1e-12)


def test_non_finite_ranges_have_no_end_point():
    got = sm.end_points([np.nan, np.inf, -np.inf, 1.0], np.zeros(4), [0.0, 0.0, 0.0])[0]
    assert np.isnan(got[:3]).all() and np.isfinite(got[3]).all()


@settings(max_examples=100, deadline=None)
@given(a=pose_arrays(4), b=pose_arrays(4))
def test_pose_algebra(a, b):
    ab = sm.compose(a, b)
    np.testing.assert_allclose(sm.compose(sm.inverse(a), ab)[:, :2], b[:, :2], atol=1e-8)
    np.testing.assert_allclose(np.cos(sm.relative(a, ab)[:, 2] - b[:, 2]), 1.0, atol=1e-9)
    ident = sm.compose(sm.inverse(a), a)
    np.testing.assert_allclose(ident, 0.0, atol=1e-9)
    # Point transforms agree with the end-point formula: b's position seen from a.
    want = end_point_complex(a[0], (0, 0, 0), 1.0, 0.0)
    got = sm.compose(a[0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(got[:2], [want.real, want.imag], atol=1e-9)


def test_wrap_angle():
    np.testing.assert_allclose(
        sm.wrap_angle([np.pi, -np.pi, 3 * np.pi / 2, 0.1]), [-np.pi, -np.pi, -np.pi / 2, 0.1]
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: sm.end_points([1.0], [0.0], [[0.0, 0.0]]), r"poses: expected shape \(N, 3\)"),
        (
            lambda: sm.end_points([1.0], [0.0], [[0.0, np.nan, 0.0]]),
            r"poses: value nan at index \(0, 1\)",
        ),
        (
            lambda: sm.end_points([1.0, 2.0, 3.0], [0.0, 1.0], [0.0, 0.0, 0.0]),
            r"ranges: expected shape \(2,\)",
        ),
        (lambda: sm.end_points([1.0], [0.0], [0.0, 0.0, 0.0], sensor_pose=[0, 0]), "sensor_pose"),
        (lambda: sm.end_points([1.0], [0.0], [0.0, 0.0, 0.0], frame="map"), "frame: 'map'"),
        (lambda: sm.compose([0, 0], [0, 0, 0]), r"a: expected shape"),
        (
            lambda: sm.end_points([1.0], ["x"], [0.0, 0.0, 0.0]),
            "angles: expected an array of real numbers",
        ),
    ],
)
def test_bad_arguments_are_named(call, match):
    with pytest.raises(sm.InvalidArgumentError, match=match):
        call()


def test_core_errors_arrive_as_package_exceptions():
    from sensormodels import _core

    with pytest.raises(sm.ShapeError, match="ranges: expected 2 values, got 3"):
        _core.end_points(np.zeros((1, 3)), [0, 0, 0], np.zeros(2), np.zeros(3), "world")
    with pytest.raises(sm.InvalidArgumentError, match="frame"):
        _core.end_points(np.zeros((1, 3)), [0, 0, 0], np.zeros(1), np.zeros(1), "up")
