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


def simulated_steps(model, count, rng, shortest=0.3):
    """Reference steps drawn from ``model`` for random motions of ``shortest``-1 m and turns."""
    gen = np.random.default_rng(rng)
    before = np.column_stack([gen.uniform(-5, 5, (count, 2)), gen.uniform(-3, 3, count)])
    motions = np.column_stack(
        [gen.uniform(shortest, 1.0, count), np.zeros(count), gen.uniform(-1, 1, count)]
    )
    after = np.array(
        [
            model.sample(b[None], m, rng=k)[0]
            for k, (b, m) in enumerate(zip(before, motions, strict=True))
        ]
    )
    return before, after, motions


def test_fit_recovers_the_alphas_that_drew_the_steps():
    truth = OdometryMotionModel(0.05, 0.01, 0.02, 0.03)
    before, after, motions = simulated_steps(truth, 4000, 1)
    fit, extra = OdometryMotionModel.fit(before, after, motions)
    assert fit.converged and fit.at_bounds == ()
    # Clean steps: the outlier share falls to nothing and the fit is the plain Gaussian one.
    assert extra["outlier_share"] < 1e-3
    plain, none = OdometryMotionModel.fit(before, after, motions, outliers=False)
    assert none == {"outlier_share": 0.0}
    for k in range(1, 5):
        name = f"alpha{k}"
        assert getattr(fit.params, name) == pytest.approx(getattr(plain.params, name), 1e-3)
    for k in range(1, 5):
        assert getattr(fit.params, f"alpha{k}") == pytest.approx(getattr(truth, f"alpha{k}"), 0.15)
    # Steps drawn without noise in the turn say so: alpha1 and alpha2 fall to their bound.
    still = OdometryMotionModel(0.0, 0.0, 0.02, 0.03)
    fit = OdometryMotionModel.fit(*simulated_steps(still, 1000, 5))[0]
    assert fit.at_bounds == ("alpha1", "alpha2")


def test_outlier_steps_leave_the_alphas_alone():
    truth = OdometryMotionModel(0.05, 0.01, 0.02, 0.03)
    before, after, motions = simulated_steps(truth, 4000, 6)
    # 5 % of the steps are glitches: a reference pose that jumps up to a metre and a turn.
    gen = np.random.default_rng(7)
    bad = gen.random(len(after)) < 0.05
    after[bad, :2] += gen.uniform(-1, 1, (int(bad.sum()), 2))
    after[bad, 2] += gen.uniform(-3, 3, int(bad.sum()))
    fit, extra = OdometryMotionModel.fit(before, after, motions)
    assert fit.converged
    assert extra["outlier_share"] == pytest.approx(bad.mean(), abs=0.01)
    for k in range(1, 5):
        assert getattr(fit.params, f"alpha{k}") == pytest.approx(getattr(truth, f"alpha{k}"), 0.15)
    # EM never lowers the mixture's likelihood.
    assert np.all(np.diff(fit.log_likelihood_trace) > -1e-9)
    # The plain Gaussian fit is pulled far off by the same glitches.
    plain = OdometryMotionModel.fit(before, after, motions, outliers=False)[0].params
    assert plain.alpha1 > 2 * truth.alpha1 and plain.alpha2 > 5 * truth.alpha2


def test_reference_noise_is_told_apart_from_the_motion_noise():
    truth = OdometryMotionModel(0.01, 0.005, 0.005, 0.01)
    before, after, motions = simulated_steps(truth, 4000, 2, shortest=0.05)
    gen = np.random.default_rng(3)
    # The reference jitters: each end pose off by 2 cm and 0.01 rad of its own.
    jittered = after + gen.standard_normal(after.shape) * [0.02, 0.02, 0.01]
    plain = OdometryMotionModel.fit(before, jittered, motions)[0]
    fit, extra = OdometryMotionModel.fit(before, jittered, motions, reference_noise=True)
    assert extra["translation_sd_m"] == pytest.approx(0.02, rel=0.2)
    assert extra["turn_sd_rad"] == pytest.approx(0.01, rel=0.2)
    # Without the reference's own term its noise inflates the alphas of the translation.
    assert plain.params.alpha3 > 1.2 * fit.params.alpha3
    assert fit.params.alpha3 == pytest.approx(0.005, rel=0.3)


def test_fit_names_what_it_cannot_use():
    with pytest.raises(sm.InvalidArgumentError, match="before, after, motions"):
        OdometryMotionModel.fit(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(sm.InvalidArgumentError, match="no step"):
        OdometryMotionModel.fit(np.zeros((2, 3)), np.zeros((2, 3)), np.full((2, 3), np.nan))
    before, after, motions = simulated_steps(OdometryMotionModel(), 200, 4)
    motions[:5] = np.nan
    assert OdometryMotionModel.fit(before, after, motions)[0].skipped == 5


def test_motion_steps_are_nav2s_updates(intel_log):
    from sensormodels.geometry import compose
    from sensormodels.learning import motion_steps

    start, end, motion = motion_steps(intel_log, 0.25, 0.2)
    per_scan = intel_log.odometry_motion()
    assert (start[1:] == end[:-1]).all() and (end > start).all()
    for s, e, m in zip(start[:50], end[:50], motion[:50], strict=True):
        acc = np.zeros(3)
        for t in range(s + 1, e + 1):
            before = acc
            acc = compose(acc, per_scan[t])
        np.testing.assert_allclose(acc, m, atol=1e-12)
        # The step ends at the first scan where it reaches either threshold, not later.
        assert np.hypot(*m[:2]) >= 0.25 or abs(m[2]) >= 0.2
        assert e == s + 1 or (np.hypot(*before[:2]) < 0.25 and abs(before[2]) < 0.2)
