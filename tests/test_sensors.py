"""The lecture's other sensors against exact answers: wheel encoders' arcs, GPS residuals, the
bumper's rates, the local tangent plane; the real sonar logs' readers; sonar mapping."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

import sensormodels as sm
from conftest import real, shared
from sensormodels.cli import main
from sensormodels.io.sonar import read_scitos, read_sonar_bag, read_udacity8
from sensormodels.sonar.mapping import build_sonar_map


def test_encoders_drive_straight_and_round_a_circle_exactly():
    m = sm.WheelEncoderModel(ticks_per_revolution=1000, wheel_radius=0.1, wheel_base=0.5)
    # 1000 ticks on both wheels: one revolution, 2 pi r straight ahead.
    np.testing.assert_allclose(m.odometry([1000, 1000]), [2 * np.pi * 0.1, 0.0, 0.0], atol=1e-12)
    # Wheels 0.5 m apart turning a quarter about a point 0.75 m to the left: the left wheel on
    # a circle of 0.5 m, the right on 1 m.
    ticks = np.array([0.5, 1.0]) * (np.pi / 2) / (2 * np.pi * 0.1) * 1000
    np.testing.assert_allclose(m.odometry(ticks), [0.75, 0.75, np.pi / 2], atol=1e-12)
    path = m.dead_reckoning(np.tile(ticks, (4, 1)))
    np.testing.assert_allclose(path[-1], [0.0, 0.0, 0.0], atol=1e-9)  # four quarters: home
    with pytest.raises(sm.InvalidArgumentError, match="wheel_base"):
        sm.WheelEncoderModel(wheel_base=0.0)


def test_encoder_slip_is_learned_from_true_motions():
    truth = sm.WheelEncoderModel(2048, 0.05, 0.3, slip=0.04, floor=0.003)
    rng = np.random.default_rng(6)
    ticks = rng.uniform(-1000, 1000, (4000, 2))  # turns within 1 rad: a pose pair tells them
    start = np.zeros((1, 3))
    after = np.vstack([truth.propagate(start, t, rng) for t in ticks[:4000]])
    before = np.zeros_like(after)
    fit = sm.WheelEncoderModel(2048, 0.05, 0.3).fit(before, after, ticks[:4000]).params
    assert fit.slip == pytest.approx(0.04, rel=0.05)
    assert fit.floor == pytest.approx(0.003, rel=0.15)


def test_gps_residuals_follow_the_mixture_and_em_recovers_it():
    p = sm.GpsParams(sigma=1.5, z_outlier=0.1, outlier_radius=30.0)
    rng = np.random.default_rng(2)
    antenna = rng.uniform(-100, 100, (100_000, 2))
    fixes = p.sample(antenna, rng)
    r2 = ((fixes - antenna) ** 2).sum(axis=1)

    # P(|e|^2 <= s) of the mixture: a chi-square of 2 dof scaled by sigma^2, and the disc's s/R^2.
    def cdf(s):
        gauss = stats.chi2.cdf(s / p.sigma**2, 2)
        return (1 - p.z_outlier) * gauss + p.z_outlier * np.minimum(s / p.outlier_radius**2, 1.0)

    assert stats.kstest(r2, cdf).pvalue > 1e-3
    fit = sm.GpsParams.fit(fixes, antenna, outlier_radius=30.0).params
    assert fit.sigma == pytest.approx(1.5, rel=0.02)
    assert fit.z_outlier == pytest.approx(0.1, rel=0.05)
    # The density integrates to 1 over the plane (polar: 2 pi r p(r)).
    from scipy import integrate

    total = integrate.quad(lambda r: 2 * np.pi * r * np.exp(p.logpdf([r, 0.0])), 0, 30, points=[5])
    assert total[0] == pytest.approx(1.0, abs=1e-6)


def test_local_tangent_plane_against_the_ellipsoid_radii():
    # One arc-second of latitude at the equator is 30.715 m (M = 6335439 m); of longitude 30.92 m.
    en = sm.to_local([1 / 3600], [1 / 3600], (0.0, 0.0))
    np.testing.assert_allclose(en, [[30.922, 30.715]], atol=2e-3)


def test_bumper_rates_are_recovered_and_contact_is_geometric():
    p = sm.BumperParams(false_positive=0.02, false_negative=0.1)
    rng = np.random.default_rng(3)
    touching = rng.uniform(size=200_000) < 0.3
    fit = sm.BumperParams.fit(p.sample(touching, rng), touching).params
    assert fit.false_positive == pytest.approx(0.02, rel=0.05)
    assert fit.false_negative == pytest.approx(0.1, rel=0.05)
    data = np.zeros((40, 40), dtype=np.int8)
    data[:, 30] = 100  # a wall at x in [1.5, 1.55)
    grid = sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))
    model = sm.BumperModel(grid, sm.Footprint.circular(0.25, margin=0.01), p)
    poses = np.array([[1.24, 1.0, 0.0], [1.2, 1.0, 0.0], [1.24, 1.0, np.pi]])
    # 1.24 + 0.26 reaches the wall; 1.2 + 0.26 does not; facing away, the front bumper is clear.
    np.testing.assert_array_equal(
        model.touching(poses), [[True, True], [False, False], [False, False]]
    )


def test_real_sonar_logs_are_read_with_their_geometry():
    scitos = read_scitos(real("sonar", "scitos_g5_ring24.data"))
    assert (len(scitos), len(scitos.ring)) == (5456, 24)
    assert scitos.no_echo_share() == pytest.approx(np.mean(scitos.ranges == np.inf))
    assert scitos.labels is not None and set(scitos.labels) >= {"Move-Forward"}
    u = read_udacity8(
        real("sonar", "udacity8_measurement.txt"), real("sonar", "udacity8_poses.txt")
    )
    assert u.ranges.shape == (413, 8) and u.poses is not None and u.poses.shape == (413, 3)
    assert np.all(np.isfinite(u.ranges) | (u.ranges == np.inf))


def test_the_pioneer_bag_gives_ranges_from_the_transducers(tmp_path):
    log = read_sonar_bag(shared("sonar", "pioneer3dx_corridor_sonar.bag"))
    assert log.ranges.shape == (663, 8)
    finite = log.ranges[np.isfinite(log.ranges)]
    assert finite.min() >= 0.39 and finite.max() < 5.0
    assert log.poses is not None and np.all(np.diff(log.stamps) > 0)
    built = build_sonar_map(log)
    assert built.hits + built.cleared + built.skipped == log.ranges.size
    assert (built.grid.state == sm.CellState.OCCUPIED).sum() > 100


def test_cli_simulates_a_sonar_ring_and_a_laser(capsys):
    arena = str(real("maps", "lse_arena.yaml"))
    assert main(["simulate", "sonar", arena, "--pose", "1.0", "1.0", "0.0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scan_time_s"] == pytest.approx(24 * 2 * 10 / sm.speed_of_sound(20.0))
    assert len(out["readings"]) == 24 and out["crosstalk_fraction"] == 0.0
    argv = [
        "simulate",
        "sonar",
        arena,
        "--pose",
        "1",
        "1",
        "0",
        "--schedule",
        "groups:24",
        "--json",
    ]
    assert main([*argv, "--speed", "330", "--max-range", "10"]) == 0
    assert json.loads(capsys.readouterr().out)["scan_time_s"] == pytest.approx(2 * 10 / 330)
    assert (
        main(["simulate", "laser", arena, "--pose", "1", "1", "0", "--beams", "9", "--json"]) == 0
    )
    assert len(json.loads(capsys.readouterr().out)["ranges"]) == 9
    assert main(["simulate", "sonar", arena, "--pose", "1", "1", "0", "--opening", "360"]) == 2
    assert "opening" in capsys.readouterr().err
    assert main(["log", "info", str(real("sonar", "scitos_g5_ring24.data")), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["transducers"] == 24
