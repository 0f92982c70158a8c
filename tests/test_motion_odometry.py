"""The odometry motion model ([PR] Tables 5.5, 5.6): samples against the density."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import sensormodels as sm
from sensormodels.models.motion_odometry import OdometryMotionModel


def decompose(a, b):
    d = b[:, :2] - a[:, :2]
    rot1 = sm.wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - a[:, 2])
    trans = np.hypot(d[:, 0], d[:, 1])
    return rot1, trans, sm.wrap_angle(b[:, 2] - a[:, 2] - rot1)


# Motions whose translation is several of its noise sd long, so a sample never runs backwards
# (which would flip its decomposition by half a turn).
@pytest.mark.parametrize("motion", [[0.5, 0.1, 0.3], [0.8, 0.6, -0.5], [1.0, 0.0, 0.0]])
def test_samples_follow_the_density(motion):
    model = OdometryMotionModel(0.05, 0.02, 0.1, 0.03)
    start = np.array([2.0, -1.0, 0.7])
    moved = model.sample(np.tile(start, (60_000, 1)), motion, rng=4)
    # The three noisy parts of each sample, against their Gaussians ([PR] Table 5.6).
    rot1, trans, rot2 = decompose(np.tile(start, (60_000, 1)), moved)
    r1 = np.arctan2(motion[1], motion[0])
    t = np.hypot(motion[0], motion[1])
    r2 = motion[2] - r1
    sd = np.sqrt([0.05 * r1**2 + 0.02 * t**2, 0.1 * t**2 + 0.03 * (r1**2 + r2**2)])
    sd = np.append(sd, np.sqrt(0.05 * r2**2 + 0.02 * t**2))
    parts = ((rot1, r1, sd[0], True), (trans, t, sd[1], False), (rot2, r2, sd[2], True))
    for part, mean, s, angle in parts:
        error = sm.wrap_angle(part - mean) if angle else part - mean
        assert stats.kstest(error, "norm", args=(0, s)).pvalue > 1e-3
    # The model's own samples score higher under its density than samples with twice the noise.
    wide = OdometryMotionModel(0.2, 0.08, 0.4, 0.12).sample(np.tile(start, (60_000, 1)), motion, 5)
    own = model.logpdf(np.tile(start, (60_000, 1)), moved, motion).mean()
    other = model.logpdf(np.tile(start, (60_000, 1)), wide, motion).mean()
    assert own > other


def test_density_is_the_product_of_the_three_gaussians():
    model = OdometryMotionModel(0.05, 0.02, 0.1, 0.03)
    rng = np.random.default_rng(2)
    before = rng.uniform(-2, 2, (50, 3))
    after = before + rng.normal(0, 0.3, (50, 3))
    motion = np.array([0.4, 0.2, 0.25])
    got = model.logpdf(before, after, motion)
    r1, t, r2 = decompose(np.zeros((1, 3)), motion[None])
    h1, ht, h2 = decompose(before, after)
    var = [
        0.05 * r1**2 + 0.02 * t**2,
        0.1 * t**2 + 0.03 * (r1**2 + r2**2),
        0.05 * r2**2 + 0.02 * t**2,
    ]
    errors = [sm.wrap_angle(r1 - h1), t - ht, sm.wrap_angle(r2 - h2)]
    want = sum(stats.norm.logpdf(e, 0, np.sqrt(v)) for e, v in zip(errors, var, strict=True))
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_bad_alphas_are_named():
    with pytest.raises(sm.InvalidArgumentError, match="alpha3: -1"):
        OdometryMotionModel(0.1, 0.1, -1.0, 0.1)
