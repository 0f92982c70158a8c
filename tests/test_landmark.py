"""The landmark model ([PR] Table 6.4, eq. 6.40): pose sampling (Table 6.5) reproduces its
feature, the noise fit, the range-only and bearing-only sensors, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import sensormodels as sm
from sensormodels.models.landmark import predict

MAP = sm.LandmarkMap.from_arrays([[3.0, 4.0], [-2.0, 1.0], [0.0, -5.0]], ids=[7, 8, 9])
PARAMS = sm.LandmarkParams(0.1, 0.05)


def test_the_bearing_is_relative_to_the_heading_as_eq_6_40_says():
    # From the origin facing +y, a landmark at (3, 4) lies atan2(4, 3) - pi / 2 off the heading
    # (the lecture's slide, without -theta, would say atan2(4, 3)).
    f = np.array([[5.0, np.arctan2(4, 3) - np.pi / 2, 0.0, 0.0]])
    model = PARAMS.bind(MAP)
    facing, unturned = model.log_likelihood(f, [[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]])
    peak = -np.log(0.1 * np.sqrt(2 * np.pi)) - np.log(0.05 * np.sqrt(2 * np.pi))
    assert facing == pytest.approx(peak, abs=1e-12)
    assert unturned < facing - 100


def test_poses_sampled_from_a_feature_reproduce_it_within_the_noise():
    model = PARAMS.bind(MAP)
    f = np.array([4.0, 0.7, 0.0, 0.0])
    poses = model.sample_poses(f, 40_000, rng=1)
    r_hat, phi_hat = predict(MAP, poses, np.zeros(len(poses), dtype=int))
    assert stats.kstest(r_hat - 4.0, "norm", args=(0, 0.1)).pvalue > 1e-3
    assert stats.kstest(sm.wrap_angle(phi_hat - 0.7), "norm", args=(0, 0.05)).pvalue > 1e-3
    # Two features pin the pose down: the samples gather where both hold.
    truth = np.array([0.5, 0.2, 0.3])
    two = model.sample(truth[None], rng=2)[0][:2]
    near = model.sample_poses(two, 2000, rng=3)
    assert np.median(np.hypot(*(near[:, :2] - truth[:2]).T)) < 0.5


def test_fit_recovers_the_noise_from_known_poses():
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(-5, 5, (3000, 2)), rng.uniform(-3, 3, 3000)])
    truth = sm.LandmarkParams(0.2, 0.03, sigma_signature=0.5)
    z = truth.bind(MAP).sample(poses, rng)  # (3000, 3, 4)
    fit = sm.LandmarkParams.fit(
        z.reshape(-1, 4), np.repeat(poses, 3, axis=0), MAP, signatures=True
    ).params
    assert fit.sigma_range == pytest.approx(0.2, rel=0.03)
    assert fit.sigma_bearing == pytest.approx(0.03, rel=0.03)
    assert fit.sigma_signature == pytest.approx(0.5, rel=0.03)


def test_range_only_beacons_ignore_the_bearing_column():
    beacons = sm.LandmarkParams(0.1, 1.0, kind="range").bind(MAP)
    f = np.array([[5.0, np.nan, np.nan, 0.0], [np.hypot(2, 1), np.nan, np.nan, 1.0]])
    got = beacons.log_likelihood(f, [[0.0, 0.0, 1.234]])
    assert got[0] == pytest.approx(2 * -np.log(0.1 * np.sqrt(2 * np.pi)), abs=1e-12)
    bearing = sm.LandmarkParams(1.0, 0.05, kind="bearing").bind(MAP)
    g = np.array([[np.nan, np.arctan2(4, 3), np.nan, 0.0]])
    assert bearing.log_likelihood(g, [[0.0, 0.0, 0.0], [9.0, 9.0, 0.0]])[0] == pytest.approx(
        -np.log(0.05 * np.sqrt(2 * np.pi)), abs=1e-12
    )


def test_bad_input_is_named():
    model = PARAMS.bind(MAP)
    pose = [[0.0, 0.0, 0.0]]
    with pytest.raises(sm.InvalidArgumentError, match="landmark 3"):
        model.log_likelihood(np.array([[1.0, 0.0, 0.0, 3.0]]), pose)
    with pytest.raises(sm.InvalidArgumentError, match="range NaN"):
        model.log_likelihood(np.array([[np.nan, 0.0, 0.0, 0.0]]), pose)
    with pytest.raises(sm.ShapeError, match="measurements"):
        model.log_likelihood(np.ones((2, 3)), pose)
    with pytest.raises(sm.InvalidArgumentError, match="sigma_range"):
        sm.LandmarkParams(0.0, 0.1)
    with pytest.raises(sm.InvalidArgumentError, match="ids: \\[5\\]"):
        MAP.rows([7, 5])
    with pytest.raises(sm.ShapeError, match="measurements"):
        sm.LandmarkParams.fit(np.zeros((3, 4)), np.zeros((2, 3)), MAP)
    with pytest.raises(sm.InvalidArgumentError, match="kind"):
        sm.LandmarkParams(kind="sonar")


def test_data_association_recovers_the_landmarks_and_gates_the_rest():
    from sensormodels.models.landmark import associate

    many = sm.LandmarkMap.from_arrays(
        np.random.default_rng(5).uniform(-10, 10, (12, 2)), signatures=np.arange(12.0)
    )
    model = sm.LandmarkParams(0.1, 0.05, sigma_signature=0.3).bind(many)
    pose = np.array([0.3, -0.2, 0.5])
    z = model.sample(pose[None], rng=6)[0]
    order = np.random.default_rng(7).permutation(12)[:8]
    features = z[order, :3]
    clutter = np.array([[30.0, 0.0, 99.0]])  # matches nothing
    got = associate(model, np.vstack([features, clutter]), pose)
    np.testing.assert_array_equal(got.rows[:8], order)
    assert got.rows[8] == -1 and np.isnan(got.distances[8])
    want = model.log_likelihood(z[order], pose[None])[0]
    assert got.log_likelihood == pytest.approx(want, rel=1e-9)
    with pytest.raises(sm.InvalidArgumentError, match="gate"):
        associate(model, features, pose, gate=1.5)


def test_per_feature_covariance_gives_the_full_gaussian():
    rng = np.random.default_rng(12)
    truth = np.array([[0.3, -0.4, 0.8]])
    f = PARAMS.bind(MAP).sample(truth, rng)[0]
    a = rng.normal(size=(3, 2, 2))
    cov2 = a @ a.transpose(0, 2, 1) * 0.01 + np.eye(2) * 1e-3  # correlated range-bearing
    cov = np.zeros((3, 3, 3))
    cov[:, :2, :2] = cov2
    cov[:, 2, 2] = np.nan  # unmeasured: anything
    poses = truth + rng.normal(0, 0.2, (50, 3))
    got = PARAMS.bind(MAP).log_likelihood(sm.LandmarkFeatures(f, cov), poses)
    r_hat, phi_hat = predict(MAP, poses[:, None, :], f[None, :, 3].astype(int))
    e = np.stack([f[None, :, 0] - r_hat, sm.wrap_angle(f[None, :, 1] - phi_hat)], axis=-1)
    want = sum(stats.multivariate_normal(np.zeros(2), cov2[k]).logpdf(e[:, k]) for k in range(3))
    assert got == pytest.approx(want, abs=1e-9)
    bad = cov.copy()
    bad[1, :2, :2] = [[0.01, 0.02], [0.02, 0.01]]
    with pytest.raises(sm.InvalidArgumentError, match="feature 1"):
        PARAMS.bind(MAP).log_likelihood(sm.LandmarkFeatures(f, bad), poses)
    with pytest.raises(sm.ShapeError, match="covariance"):
        sm.LandmarkFeatures(f, cov[:2])
