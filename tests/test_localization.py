"""Monte Carlo localization: resampling, a tracking run on the embedded log, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sensormodels as sm
from sensormodels.evaluation.localization import fit_threshold, run_localization
from sensormodels.localization import (
    AugmentedMCL,
    KLDSampling,
    MonteCarloLocalization,
    Relocalization,
    clusters,
    low_variance_resample,
)


def test_low_variance_resampling_keeps_the_weights_expectation():
    rng = np.random.default_rng(0)
    weights = rng.gamma(0.5, size=200)
    weights /= weights.sum()
    f = np.sin(np.arange(200) * 0.37) + np.arange(200) * 0.01
    means = [f[low_variance_resample(weights, rng)].mean() for _ in range(4000)]
    # Unbiased: the average over resamplings is the weighted mean.
    assert np.mean(means) == pytest.approx(np.sum(weights * f), abs=3 * np.std(means) / 60)
    # Each particle is drawn floor(N w) or ceil(N w) times.
    counts = np.bincount(low_variance_resample(weights, rng), minlength=200)
    assert np.all(np.abs(counts - 200 * weights) < 1.0 + 1e-9)


def test_tracking_on_a_piece_of_the_embedded_log_stays_within_0_1_m(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    piece = intel_log.select(slice(200, 260))
    info, estimates = run_localization(piece, grid, particles=3000, rng=3)
    errors = np.hypot(*(estimates[:, :2] - piece.poses[:, :2]).T)
    assert info["converged"] and info["converged_at_scan"] == 0
    assert errors.max() < 0.1, errors.max()
    # The particles' mean alone, before the refinement: within 0.2 m throughout.
    _, raw_estimates = run_localization(piece, grid, particles=3000, rng=3, refine=False)
    assert np.hypot(*(raw_estimates[:, :2] - piece.poses[:, :2]).T).max() < 0.2


def test_kld_sampling_shrinks_a_concentrated_cloud_and_keeps_a_spread_one(intel_log):
    kld = KLDSampling()
    rng = np.random.default_rng(0)
    tight = rng.normal([5.0, 5.0, 0.0], [0.05, 0.05, 0.02], (20_000, 3))
    spread = np.column_stack(
        [rng.uniform(0, 30, 20_000), rng.uniform(0, 30, 20_000), rng.uniform(-3, 3, 20_000)]
    )
    assert kld.count(tight) == kld.min_particles
    assert kld.count(spread) == 20_000
    # Three bins, all met within the first 50 draws: the bound for three (Fox 2003).
    few = np.repeat(np.array([[0.25, 0.25, 0.05], [5.25, 0.25, 0.05], [0.25, 5.25, 1.0]]), 400, 0)
    small = KLDSampling(min_particles=50)
    assert small.count(rng.permutation(few)) == int(
        np.ceil(sm._core.kld_sample_sizes(3, 0.05, 2.326)[3])
    )
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 5000, rng=1, kld=kld)
    mcl.initialize(intel_log.poses[0], np.diag([0.05, 0.05, 0.02]) ** 2)
    mcl.resample()
    assert len(mcl.particles) == kld.min_particles == len(mcl.log_weights)


def test_all_max_range_scan_leaves_the_weights_and_bad_input(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 50, rng=1)
    mcl.initialize_global()
    mcl.log_weights = np.log(np.random.default_rng(0).dirichlet(np.ones(50)))
    before = mcl.log_weights.copy()
    blind = sm.LaserScan.from_angles(
        np.full(180, np.inf), intel_log.angles, range_min=0.0, range_max=intel_log.range_max
    )
    mcl.update(blind)
    np.testing.assert_array_equal(mcl.log_weights, before)
    with pytest.raises(sm.InvalidArgumentError, match="n_particles: 0"):
        MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 0)
    with pytest.raises(sm.InvalidArgumentError, match="motion"):
        mcl.predict([np.nan, 0.0, 0.0])
    with pytest.raises(sm.InvalidArgumentError, match="no odometry"):
        run_localization(dataclasses.replace(intel_log, odometry_end=None), grid)
    far = sm.OccupancyGrid(np.zeros((20, 20), dtype=np.uint8), 0.05, (100.0, 100.0, 0.0))
    with pytest.raises(sm.InvalidArgumentError, match="poses lie outside it"):
        run_localization(intel_log, far)
    with pytest.raises(sm.InvalidArgumentError, match="no log_likelihood"):
        MonteCarloLocalization(
            grid, sm.BeamParams(0.7, 0.1, 0.1, 0.1, 0.1, 0.5, 30.0), sm.OdometryMotionModel(), 10
        )


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("tempering", np.nan),
        ("tempering", -1.0),
        ("tempering", 0.0),
        ("max_beams", 0),
        ("max_beams", 2.5),
        ("n_particles", 2.7),
    ],
)
def test_the_filter_refuses_bad_settings_at_construction(argument, value):
    # Before any update: these used to pass until the first scan (or were truncated).
    grid = sm.OccupancyGrid(np.zeros((20, 20), dtype=np.uint8), 0.05)
    model = sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, 10.0, 1.0))
    settings = {"n_particles": 10, argument: value}
    with pytest.raises(sm.InvalidArgumentError, match=argument):
        MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), **settings)


@pytest.mark.parametrize(
    "poses", [np.array([[1 + 1j, 0, 0]]), np.array([["1", "0", "0"]]), np.array([[None, 0, 0]])]
)
def test_arrays_of_complex_string_or_object_dtype_are_refused(poses):
    grid = sm.OccupancyGrid(np.zeros((20, 20), dtype=np.uint8), 0.05)
    with pytest.raises(sm.InvalidArgumentError, match="poses: expected an array of real numbers"):
        sm.RayCaster(grid, max_range=5.0).cast(poses, np.zeros(3))


def test_augmented_mcl_injects_particles_when_the_fit_drops(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    # Resampling only when called, to see each step.
    mcl = MonteCarloLocalization(
        grid,
        model,
        sm.OdometryMotionModel(),
        2000,
        rng=2,
        recovery=(0.01, 0.5),
        resample_threshold=0.0,
    )
    here = intel_log.poses[300]
    mcl.initialize(here, np.diag([0.02, 0.02, 0.01]) ** 2)
    for _ in range(5):  # a good fit: the averages agree, nothing is injected
        mcl.update(intel_log.scan(300))
        mcl.resample()
    assert np.hypot(*(mcl.particles[:, :2] - here[:2]).T).max() < 0.5
    assert mcl.log_w[1] > mcl.log_w[0]  # improving fit: no injection
    mcl.particles[:, 2] += np.pi / 2  # kidnapped: the robot turned a quarter, unseen
    mcl.update(intel_log.scan(300))
    assert mcl.log_w[1] > mcl.log_w[0] - 0.05  # one bad scan: the fast average halves
    for _ in range(3):
        mcl.update(intel_log.scan(300))
    assert mcl.log_w[1] < mcl.log_w[0] - 1.0
    mcl.resample()
    far = np.hypot(*(mcl.particles[:, :2] - here[:2]).T) > 2.0
    share = 1.0 - np.exp(mcl.log_w[1] - mcl.log_w[0])
    assert far.mean() == pytest.approx(share, abs=0.05) and far.mean() > 0.2
    with pytest.raises(sm.InvalidArgumentError, match="recovery"):
        MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 10, recovery=(0.5, 0.1))


def test_nav2s_recovery_averages_over_the_count_and_restarts_after_injecting(intel_log):
    # [PR]'s w_avg is the mean likelihood; nav2's (pf.c) that over the particle count.
    nav2 = AugmentedMCL(0.01, 0.5, nav2=True)
    assert nav2.follow(None, np.log(2.0), 4) == pytest.approx((np.log(0.5), np.log(0.5)))
    assert AugmentedMCL(0.01, 0.5).follow(None, np.log(2.0), 4) == pytest.approx(
        (np.log(2.0), np.log(2.0))
    )
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(
        grid, model, sm.OdometryMotionModel(), 2000, rng=2, recovery=nav2, resample_threshold=0.0
    )
    here = intel_log.poses[300]
    mcl.initialize(here, np.diag([0.02, 0.02, 0.01]) ** 2)
    mcl.update(intel_log.scan(300))
    mcl.particles[:, 2] += np.pi / 2  # kidnapped
    for _ in range(4):
        mcl.update(intel_log.scan(300))
    assert mcl.log_w is not None and mcl.log_w[1] < mcl.log_w[0] - 1.0
    mcl.resample()
    assert (np.hypot(*(mcl.particles[:, :2] - here[:2]).T) > 2.0).mean() > 0.2
    assert mcl.log_w is None  # both averages restart from the next scan's
    mcl.update(intel_log.scan(300))
    assert mcl.log_w[0] == mcl.log_w[1]
    before = mcl.particles[:, 0].copy()
    mcl.resample()  # the averages agree: nothing injected, every particle one of the cloud's
    assert np.isin(mcl.particles[:, 0], before).all()


def test_annealing_keeps_the_effective_sample_size(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(
        grid, model, sm.OdometryMotionModel(), 4000, rng=5, min_ess=0.3, resample_threshold=0.0
    )
    mcl.initialize_global()
    mcl.update(intel_log.scan(100))
    # A global cloud under one full scan would keep a handful of particles; annealed, 30 %.
    assert mcl.effective_sample_size == pytest.approx(0.3 * 4000, rel=1e-3)
    assert 0.0 < mcl.applied_tempering < 0.05
    full = MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 4000, rng=5)
    full.initialize_global()
    full.resample_threshold = 0.0
    full.update(intel_log.scan(100))
    assert full.effective_sample_size < 10
    # A tracked cloud: the full update keeps enough, so nothing is annealed.
    mcl.initialize(intel_log.poses[100], np.diag([0.01, 0.01, 0.005]) ** 2)
    mcl.update(intel_log.scan(100))
    assert mcl.applied_tempering == 1.0
    with pytest.raises(sm.InvalidArgumentError, match="min_ess"):
        MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 10, min_ess=1.5)


def test_clusters_join_neighbouring_bins_and_wrap_the_heading():
    rng = np.random.default_rng(4)
    a = np.column_stack(
        [rng.normal(0, 0.3, 300), rng.normal(0, 0.3, 300), rng.normal(np.pi, 0.05, 300)]
    )
    b = np.column_stack(
        [rng.normal(5, 0.3, 200), rng.normal(0, 0.3, 200), rng.normal(0, 0.05, 200)]
    )
    labels = clusters(np.vstack([a, sm.geometry.wrap_angle(b)]))
    # The first group straddles +-pi (headings on both sides) and is still one cluster.
    assert np.ptp(sm.geometry.wrap_angle(a[:, 2])) > 6
    assert len(set(labels[:300])) == 1 and len(set(labels[300:])) == 1
    assert labels[0] != labels[300]


def test_estimate_is_the_heaviest_clusters_mean(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(grid, model, sm.OdometryMotionModel(), 10, rng=0)
    here, there = intel_log.poses[100], intel_log.poses[400]
    mcl.particles = np.vstack([np.repeat(here[None], 6, 0), np.repeat(there[None], 4, 0)])
    mcl.particles[:6, 0] += np.linspace(-0.1, 0.1, 6)
    mcl.log_weights = np.log(np.full(10, 0.1))
    mean, cov = mcl.estimate()
    # The plain mean over all particles would lie between the two places.
    np.testing.assert_allclose(mean, here, atol=1e-12)
    assert cov[0, 0] == pytest.approx(np.var(np.linspace(-0.1, 0.1, 6)))


def test_relocalization_redraws_particles_where_the_fit_stays_poor(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    fit_scans = np.arange(1, len(intel_log), 4)
    threshold = fit_threshold(intel_log.select(fit_scans), grid)
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0, normalize=True)
    )
    rule = Relocalization(threshold, window=5, share=0.5)

    def run(start: np.ndarray) -> MonteCarloLocalization:
        mcl = MonteCarloLocalization(
            grid,
            model,
            sm.OdometryMotionModel(0.1, 0.05, 0.1, 0.05),
            2000,
            sensor_pose=intel_log.sensor_pose,
            rng=1,
            relocalize=rule,
            tempering=0.15,
            max_beams=None,
        )
        mcl.initialize(start, np.diag([0.05, 0.05, 0.02]) ** 2)
        motion = intel_log.odometry_motion()
        for k in range(300, 305):
            mcl.predict(motion[k])
            mcl.update(intel_log.scan(k))
        return mcl

    # Tracked from the right place: the fit stays above the threshold, nothing is redrawn.
    right = run(intel_log.poses[299])
    assert right.relocalized == 0 and min(right.fits) > threshold
    # Started 2 m and a quarter turn off: at the end of a window of poor fits half the
    # particles are redrawn over the free cells.
    wrong = run(intel_log.poses[299] + [2.0, 0.0, np.pi / 2])
    assert wrong.relocalized == 1 and len(wrong.particles) == 2000
    centre = np.median(wrong.particles[:, :2], axis=0)
    spread = np.hypot(*(wrong.particles[:, :2] - centre).T) > 1.0
    assert spread.mean() == pytest.approx(0.5, abs=0.05)
    with pytest.raises(sm.InvalidArgumentError, match="share"):
        Relocalization(threshold, share=0.0)
    with pytest.raises(sm.InvalidArgumentError, match="window"):
        Relocalization(threshold, window=0)


def test_estimate_after_an_annealed_update_uses_the_scans_full_posterior(intel_log):
    grid = sm.build_map(intel_log, 0.05).grid
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, intel_log.range_max, 1.0)
    )
    mcl = MonteCarloLocalization(
        grid, model, sm.OdometryMotionModel(), 4000, rng=3, min_ess=0.3, resample_threshold=0.0
    )
    truth = intel_log.poses[300]
    # A wide cloud centred 0.25 m beside the robot: annealing keeps much of it effective.
    mcl.initialize(truth + np.array([0.25, 0.0, 0.0]), np.diag([0.3, 0.3, 0.1]) ** 2)
    mcl.update(intel_log.scan(300))
    assert mcl.applied_tempering < 1.0  # annealed: 30 % of the particles stay effective
    w = mcl.weights  # the annealed weights (no resampling here)
    annealed_mean = np.sum(w[:, None] * mcl.particles[:, :2], axis=0)
    estimate, _ = mcl.estimate()
    off = np.hypot(*(estimate[:2] - truth[:2]))
    assert off < 0.05
    assert np.hypot(*(annealed_mean - truth[:2])) > 2 * off
    with pytest.raises(sm.InvalidArgumentError, match="quantile"):
        fit_threshold(intel_log.select(slice(0, 5)), grid, quantile=1.0)
