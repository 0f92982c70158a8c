"""nav2_amcl's laser scoring reproduced, the learned models translated into nav2's numbers, and
the filter in nav2 mode reading a file's numbers exactly."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import sensormodels as sm
from conftest import shared
from sensormodels import learning, presets
from sensormodels.evaluation.held_out import held_out_split
from sensormodels.io.amcl import AmclSettings, parameter_document, write_amcl
from sensormodels.localization import AugmentedMCL
from sensormodels.mapping import build_map
from sensormodels.nav2 import Nav2Laser, Nav2LaserModel, ranking_set, translate
from sensormodels.nav2.filter import nav2_filter
from sensormodels.nav2.sharpness import blended, blended_alphas, flattest, within_share


@pytest.fixture(scope="module")
def intel(intel_log):
    map_scans, fit_scans, score_scans = held_out_split(len(intel_log))
    grid = build_map(intel_log.select(map_scans), 0.05).grid
    return intel_log, grid, fit_scans, score_scans


def nav2_caster(grid, range_max):
    return sm.RayCaster(grid, "bresenham", range_max, unknown="occupied", off_map="hit")


def test_the_scorings_are_the_ones_nav2_weights_reproduces(intel):
    log, grid, _, scans = intel
    rng = np.random.default_rng(0)
    beam = sm.BeamParams(0.5, 0.05, 0.05, 0.5, 0.2, 0.1, log.range_max, normalize=True)
    numbers = (beam.z_hit, beam.z_rand, 0.2, beam.z_short, beam.z_max, 0.1)
    nav2_beam = Nav2LaserModel(Nav2Laser("beam", *numbers), grid, log.range_max)
    field = sm.LikelihoodFieldParams(0.5, 0.5, 0.2, log.range_max, 2.0).bind(grid)
    nav2_field = Nav2LaserModel(Nav2Laser("likelihood_field", 0.5, 0.5, 0.2), grid, log.range_max)
    for k in scans[:5]:
        poses = log.poses[k] + rng.normal(0, [0.3, 0.3, 0.1], (40, 3))
        scan = log.scan(k)
        expected = sm.BeamModel(beam, nav2_caster(grid, log.range_max)).nav2_weights(scan, poses)
        got = nav2_beam.log_likelihood(scan, poses, max_beams=60)
        np.testing.assert_allclose(got, np.log(expected), atol=1e-12)
        got = nav2_field.log_likelihood(scan, poses, max_beams=60)
        np.testing.assert_allclose(got, np.log(field.nav2_weights(scan, poses)), atol=1e-12)


def test_the_prob_model_multiplies_the_beams_pz(intel):
    """likelihood_field_prob against a loop over the beams written from nav2's source."""
    log, grid, _, scans = intel
    laser = Nav2Laser("likelihood_field_prob", 0.3, 0.7, 0.15, laser_likelihood_max_dist=1.5)
    model = Nav2LaserModel(laser, grid, log.range_max)
    dist = sm.distance_transform(grid, unknown="free")
    scan, pose = log.scan(scans[3]), log.poses[scans[3]] + [0.1, -0.05, 0.02]
    step = (len(scan) - 1) // 59
    total = 0.0
    for i in range(0, len(scan), step):
        z = scan.ranges[i] if scan.ranges[i] > scan.range_min else log.range_max
        if not z < log.range_max:
            continue
        a = pose[2] + scan.angles[i]
        x, y = pose[0] + z * np.cos(a), pose[1] + z * np.sin(a)
        col = int(np.floor((x - grid.origin[0]) / grid.resolution + 0.5))
        row = int(np.floor((y - grid.origin[1]) / grid.resolution + 0.5))
        inside = 0 <= col < grid.width and 0 <= row < grid.height
        d = min(float(dist[row, col]), 1.5) if inside else 1.5
        total += np.log(0.3 * np.exp(-d * d / (2 * 0.15**2)) + 0.7 / log.range_max)
    assert model.log_likelihood(scan, pose[None], max_beams=60)[0] == pytest.approx(total, 1e-12)


def _held_out_shares(log, grid, fit_scans, score_scans, rng):
    """Per nav2 model: (translated, nav2 defaults) rankings on the held-out scans."""
    distances = learning.end_point_distances(log, grid, fit_scans)
    field = sm.LikelihoodFieldParams.fit(distances, log.range_max).params
    data = learning.beam_data(log, grid, fit_scans)
    beam = sm.BeamParams.fit(data.z, data.z_exp, log.range_max).params
    out = {}
    for kind, learned in (
        ("beam", beam),
        ("likelihood_field", field),
        ("likelihood_field_prob", field),
    ):
        fit_set = ranking_set(log, grid, fit_scans[::2], kind, rng=rng)
        held = ranking_set(log, grid, score_scans, kind, rng=rng + 1)
        translated = translate(learned, fit_set, kind).laser
        defaults = Nav2Laser.from_document(presets.NAV2, kind)
        out[kind] = (held, translated, defaults)
    return out


def _check_rankings(rankings):
    for kind, (held, translated, defaults) in rankings.items():
        # The reference's share of nav2's weight against 20 poses 5 cm / 0.03 rad around it.
        assert held.mean_log_share(translated) > held.mean_log_share(defaults), kind
    held, translated, defaults = rankings["likelihood_field_prob"]
    # The product model also wins as many pairs as nav2's defaults.
    assert held.pairwise_share(translated) >= held.pairwise_share(defaults)


def test_the_exported_file_ranks_the_reference_better_than_nav2s_defaults_intel(intel):
    log, grid, fit_scans, score_scans = intel
    _check_rankings(_held_out_shares(log, grid, fit_scans, score_scans, 3))


def test_the_exported_file_ranks_the_reference_better_than_nav2s_defaults_fr079():
    log = sm.read_log(shared("carmen", "freiburg-079-corrected.log.gz"))
    map_scans, fit_scans, score_scans = held_out_split(len(log))
    grid = build_map(log.select(map_scans), 0.05).grid
    _check_rankings(_held_out_shares(log, grid, fit_scans[::3], score_scans[::3], 5))


def test_a_file_reaches_nav2_mode_number_for_number(intel, tmp_path):
    log, grid, fit_scans, _ = intel
    field = sm.LikelihoodFieldParams.fit(
        learning.end_point_distances(log, grid, fit_scans), log.range_max
    ).params
    translation = translate(field, ranking_set(log, grid, fit_scans[::4], "likelihood_field_prob"))
    motion = sm.OdometryMotionModel(0.011, 0.0022, 0.033, 0.0044)
    for style in ("nav2", "ros1"):
        path = write_amcl(
            tmp_path / f"{style}.yaml", AmclSettings(field, motion, 45), style, translation.laser
        )
        if style == "nav2":
            written = yaml.safe_load(path.read_text())["amcl"]["ros__parameters"]
            assert written["laser_model_type"] == "likelihood_field_prob"
        mcl = nav2_filter(parameter_document(path), grid, log, 0)
        assert mcl.sensor_model.laser == translation.laser  # model type included
        assert mcl.motion_model == motion and mcl.max_beams == 45
        assert mcl.kld is not None and mcl.kld.min_particles == 500 and mcl.n == 2000
        assert mcl.recovery is None  # nav2's default alpha_slow = alpha_fast = 0
    # A file that asks for recovery gets nav2's own (averages over the count, restarts).
    doc = parameter_document(path) | {"recovery_alpha_slow": 0.001, "recovery_alpha_fast": 0.1}
    assert nav2_filter(doc, grid, log, 0).recovery == AugmentedMCL(0.001, 0.1, nav2=True)


def test_bad_nav2_numbers_are_named():
    with pytest.raises(sm.InvalidArgumentError, match="laser_model_type: 'beams'"):
        Nav2Laser("beams", 0.5, 0.5, 0.2)
    with pytest.raises(sm.InvalidArgumentError, match="z_rand: -0.1"):
        Nav2Laser("beam", 0.5, -0.1, 0.2)
    with pytest.raises(sm.InvalidArgumentError, match="sigma_hit"):
        Nav2Laser("likelihood_field", 0.5, 0.5, 0.0)


def test_sharpness_blends_toward_nav2s_default_laser():
    laser = Nav2Laser("beam", 0.9, 0.01, 0.05, 0.02, 0.03, 0.5)
    assert blended(laser, 1.0) == laser
    defaults = Nav2Laser.from_document(presets.NAV2, "beam")
    assert blended(laser, 0.0) == defaults
    half = blended(laser, 0.5)
    assert half.laser_model_type == "beam"
    assert half.z_hit == pytest.approx((0.9 + presets.NAV2["z_hit"]) / 2)
    assert half.sigma_hit == pytest.approx((0.05 + presets.NAV2["sigma_hit"]) / 2)
    assert half.lambda_short == pytest.approx((0.5 + presets.NAV2["lambda_short"]) / 2)
    # The alphas alike: nav2's 0.2 at blend 0.
    learned = {"alpha1": 0.02, "alpha2": 0.004, "alpha3": 0.006, "alpha4": 0.01}
    assert blended_alphas(learned, 1.0) == learned
    assert blended_alphas(learned, 0.0) == {k: 0.2 for k in learned}
    assert blended_alphas(learned, 0.75)["alpha1"] == pytest.approx(0.75 * 0.02 + 0.25 * 0.2)


def test_a_blend_is_scored_by_the_usable_scans_it_follows_within_20_cm():
    reference = np.zeros((10, 3))
    estimates = reference.copy()
    estimates[:4, 0] = 0.5  # four scans 0.5 m off
    estimates[4, 1] = 0.15  # 15 cm off: within
    estimates[5:, 2] = 1.0  # heading off: the score is the position's alone
    usable = np.ones(10, dtype=bool)
    assert within_share(estimates, reference, usable) == pytest.approx(0.6)
    usable[:2] = False  # scans the reference is not sure of do not count
    assert within_share(estimates, reference, usable) == pytest.approx(6 / 8)
    assert within_share(estimates, reference, np.zeros(10, dtype=bool)) == 0.0


def test_the_flattest_blend_that_tracks_as_well_as_the_best_is_chosen():
    # 0.5 scores 0.72, within 0.95 of the best 0.75 (0.7125); 0.25 does not.
    assert flattest({1.0: 0.55, 0.9: 0.72, 0.75: 0.75, 0.5: 0.72, 0.25: 0.70}) == 0.5
    assert flattest({1.0: 0.54, 0.75: 0.23, 0.5: 0.02}) == 1.0
    assert flattest({1.0: 0.0, 0.5: 0.0}) == 0.5  # nothing tracks: the flattest
