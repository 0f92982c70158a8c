"""The velocity motion model ([PR] Tables 5.1, 5.3): samples against the density."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import sensormodels as sm
from sensormodels.localization import MonteCarloLocalization

ALPHAS = (0.05, 0.02, 0.03, 0.08, 0.01, 0.02)


def noise_sd(v, w):
    a = np.asarray(ALPHAS)
    return np.sqrt(
        [a[0] * v**2 + a[1] * w**2, a[2] * v**2 + a[3] * w**2, a[4] * v**2 + a[5] * w**2]
    )


@pytest.mark.parametrize("control", [(1.0, 0.4), (0.8, -0.6), (-0.5, 0.3), (1.2, 0.0)])
def test_samples_follow_the_noise_of_table_5_3(control):
    model = sm.VelocityMotionModel(*ALPHAS)
    start = np.tile([1.0, -2.0, 0.4], (40_000, 1))
    moved = model.sample(start, control, 0.5, rng=3)
    # The velocities that produced each sample, recovered by Table 5.1's inverse, are the
    # control plus Gaussian noise of Table 5.3's variances.
    executed = model.controls(start, moved, 0.5)
    target = [control[0], control[1], 0.0]
    for k, s in enumerate(noise_sd(*control)):
        assert stats.kstest(executed[:, k] - target[k], "norm", args=(0, s)).pvalue > 1e-3
    # The density is the product of the three Gaussians at the recovered velocities.
    want = sum(
        stats.norm.logpdf(executed[:, k] - target[k], scale=s)
        for k, s in enumerate(noise_sd(*control))
    )
    np.testing.assert_allclose(model.logpdf(start, moved, control, 0.5), want, rtol=1e-9, atol=1e-9)
    # Its own samples score higher than samples with twice the noise.
    wide = sm.VelocityMotionModel(*(4 * a for a in ALPHAS)).sample(start, control, 0.5, rng=4)
    assert (
        model.logpdf(start, moved, control, 0.5).mean()
        > model.logpdf(start, wide, control, 0.5).mean()
    )


def test_noise_free_motion_is_the_circle():
    model = sm.VelocityMotionModel(0, 0, 0, 0, 0, 0)
    moved = model.sample([[0.0, 0.0, 0.0]], (np.pi, np.pi / 2), 1.0)
    np.testing.assert_allclose(moved, [[2.0, 2.0, np.pi / 2]], atol=1e-12)


def test_bad_input_is_named():
    with pytest.raises(sm.InvalidArgumentError, match="alpha6: -1"):
        sm.VelocityMotionModel(0.1, 0.1, 0.1, 0.1, 0.1, -1.0)
    with pytest.raises(sm.InvalidArgumentError, match="dt"):
        sm.VelocityMotionModel().sample([[0.0, 0.0, 0.0]], (1.0, 0.0), 0.0)


def test_the_filter_predicts_with_velocity_controls(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    field = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(grid, field, sm.VelocityMotionModel(*ALPHAS), 2000, rng=0)
    start = intel_log.poses[10]
    mcl.initialize(start, np.diag([1e-6, 1e-6, 1e-6]))
    mcl.predict([0.5, 0.0, 2.0])  # 0.5 m/s straight on for 2 s
    mean = mcl.particles.mean(axis=0)
    ahead = start[:2] + np.array([np.cos(start[2]), np.sin(start[2])])
    assert np.hypot(*(mean[:2] - ahead)) < 0.02
    with pytest.raises(sm.InvalidArgumentError, match=r"\(v, w, dt\)"):
        mcl.predict([0.5, np.nan, 1.0])
