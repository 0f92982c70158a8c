"""Learning the beam model from a log and a map: pairing, the held-out protocol, per-angle fits."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from sensormodels import learning
from sensormodels.evaluation.held_out import held_out_split
from sensormodels.io.amcl import read_amcl
from sensormodels.scan import ScanLog


def walled_room():
    """A 10 m x 10 m room of 0.1 m cells with 0.2 m walls, free inside."""
    data = np.zeros((100, 100), dtype=np.int8)
    data[:2, :] = data[-2:, :] = data[:, :2] = data[:, -2:] = 100
    return sm.OccupancyGrid(data, 0.1)


def room_log(ranges, poses, angles):
    return ScanLog(
        ranges=np.asarray(ranges, dtype=float),
        angle_min=float(angles[0]),
        angle_increment=float(angles[1] - angles[0]),
        range_min=0.1,
        range_max=20.0,
        stamps=np.arange(len(poses), dtype=float),
        poses=np.asarray(poses, dtype=float),
        pose_kind="corrected",
    )


def test_beam_data_pairs_readings_with_ray_cast_ranges_and_counts_what_it_skips():
    grid = walled_room()
    angles = np.array([0.0, np.pi / 2, np.pi])
    poses = [[5.0, 5.0, 0.0], [3.0, 5.0, 0.0]]
    log = room_log([[4.7, np.nan, 0.05], [6.9, np.inf, 2.8]], poses, angles)
    data = learning.beam_data(log, grid)
    # Walls start at x = 9.8 (inner face) and x = 0.2: from x = 5, 4.8 and 4.8 m; from 3, 6.8.
    np.testing.assert_allclose(data.z_exp, [4.8, 6.8, 4.8, 2.8])
    np.testing.assert_array_equal(data.z, [4.7, 6.9, np.inf, 2.8])
    np.testing.assert_array_equal(data.scan, [0, 1, 1, 1])
    assert data.skipped == {"invalid": 2, "too_close": 0}
    with pytest.raises(sm.SensorModelsError, match="no reliable poses"):
        learning.beam_data(ScanLog(**{**log.__dict__, "pose_kind": "odometry"}), grid)


def test_held_out_split_is_disjoint_and_covers_the_log():
    m, f, s = held_out_split(1001)
    assert not (set(m) & set(f) or set(m) & set(s) or set(f) & set(s))
    assert len(m) + len(f) + len(s) == 1001
    assert f.min() < 10 and f.max() > 990 and s.max() > 990  # interleaved, not blocks


def test_incidence_angles_on_a_known_wall():
    grid = walled_room()
    # From (5, 1), beams at bearings 0 and 50 deg hit the east wall (normal along x), 100 deg
    # the north wall 10 deg off its normal, 150 deg the west wall 30 deg off it.
    angles = np.radians([0.0, 50.0, 100.0, 150.0])
    log = room_log([[4.8, 5.5, 9.0, 9.0]], [[5.0, 1.0, 0.0]], angles)
    data = learning.beam_data(log, grid)
    got = learning.incidence_angles(grid, data, log.poses, log.sensor_pose)
    np.testing.assert_allclose(np.degrees(got), [0.0, 50.0, 10.0, 30.0], atol=1.0)


def test_fit_by_angle_recovers_an_angle_dependent_sigma():
    rng = np.random.default_rng(4)
    n = 60_000
    angle = rng.uniform(0, np.pi / 2, n)
    z_exp = rng.uniform(1.0, 8.0, n)
    sigma = np.where(angle < np.pi / 4, 0.03, 0.12)
    z = np.where(rng.uniform(size=n) < 0.9, z_exp + rng.normal(0, sigma), rng.uniform(0, 20, n))
    data = learning.BeamData(z, z_exp, angle, angle, np.zeros(n, int), 20.0)
    fits = learning.fit_by_angle(data, angle, bins=np.array([0, np.pi / 4, np.pi / 2]))
    assert [f.beams for f in fits] == [
        int((angle < np.pi / 4).sum()),
        int((angle >= np.pi / 4).sum()),
    ]
    assert fits[0].fit.params.sigma_hit == pytest.approx(0.03, rel=0.03)
    assert fits[1].fit.params.sigma_hit == pytest.approx(0.12, rel=0.03)


def test_defaults_and_parameter_files(tmp_path):
    nav2 = read_amcl("nav2-defaults", 30.0, "beam").laser
    # nav2's weights sum to 1.1: normalised, in proportion.
    assert nav2.z_hit == pytest.approx(0.5 / 1.1) and nav2.max_range == 30.0
    assert read_amcl("ros1-defaults", 30.0, "beam").laser.z_hit == pytest.approx(0.95 / 1.15)
    amcl = tmp_path / "amcl.yaml"
    amcl.write_text("amcl:\n  ros__parameters:\n    z_hit: 0.8\n    z_rand: 0.2\n")
    with pytest.raises(sm.FileFormatError, match="laser_model_type: missing"):
        read_amcl(amcl, 30.0)
    with pytest.raises(sm.InvalidArgumentError, match="not a file"):
        read_amcl(tmp_path / "none.yaml", 30.0)


def test_incidence_params_learn_each_bin_and_send_the_few_to_the_fit_of_all():
    rng = np.random.default_rng(8)
    n = 60_000
    phi = rng.uniform(0, np.pi / 2, n)
    phi[:3000] = np.nan  # no wall: the unresolved model's
    phi[3000:3100] = 1.5  # the last bin: 100 readings, fewer than min_beams
    phi[3100:] = np.clip(phi[3100:], 0, 1.4)
    z_exp = rng.uniform(1.0, 8.0, n)
    sigma = np.select([np.isnan(phi), phi < 0.7], [0.2, 0.03], 0.1)
    hit = rng.uniform(size=n) < 0.9
    z = np.where(hit, z_exp + rng.normal(0, sigma), rng.uniform(0, 20, n))
    edges = (0.0, 0.7, 1.45, np.pi / 2)
    fitted = sm.IncidenceParams.fit(z, z_exp, phi, 20.0, edges, "constant", min_beams=2000)
    got = [m.sigma_hit for m in fitted.bins]
    assert got[0] == pytest.approx(0.03, rel=0.05) and got[1] == pytest.approx(0.1, rel=0.05)
    assert fitted.bins[2] == sm.BeamParams.fit(z, z_exp, 20.0).params  # too few: the fit of all
    assert fitted.unresolved.sigma_hit == pytest.approx(0.2, rel=0.1)
    np.testing.assert_array_equal(
        fitted.bin_of([np.nan, 0.0, 0.69, 0.7, np.pi / 2]), [-1, 0, 0, 1, 2]
    )
    # Scored: each reading by its bin's model.
    want = np.where(phi < 0.7, fitted.bins[0].logpdf(z, z_exp), fitted.bins[1].logpdf(z, z_exp))
    want = np.where(np.isnan(phi), fitted.unresolved.logpdf(z, z_exp), want)
    want = np.where(phi == 1.5, fitted.bins[2].logpdf(z, z_exp), want)
    np.testing.assert_allclose(fitted.logpdf(z, z_exp, phi), want, rtol=1e-12)
    with pytest.raises(sm.InvalidArgumentError, match="edges"):
        sm.IncidenceParams((0.5, 0.2), (fitted.unresolved,), fitted.unresolved)


def test_select_beam_model_refits_the_best_on_every_scan_it_was_given(intel_log):
    grid = sm.build_map(intel_log.select(np.arange(0, len(intel_log), 2)), 0.05).grid
    scans = np.arange(1, len(intel_log), 4)
    chosen = learning.select_beam_model(intel_log, grid, scans, ("constant", "linear"))
    assert chosen.name == max(chosen.scores, key=chosen.scores.get)
    data = learning.beam_data(intel_log, grid, scans)
    assert chosen.model == learning.fit_candidate(chosen.name, data, grid, intel_log)
    with pytest.raises(sm.InvalidArgumentError, match="candidates"):
        learning.select_beam_model(intel_log, grid, scans, ("quadratic",))
