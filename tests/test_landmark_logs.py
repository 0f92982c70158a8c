"""Landmarks on logs: the range's calibration, location from range and bearing, the pose-free
noise fit and map audit, the readers, the filter along a log and the noise it learns without
ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import io as sio
from scipy import stats

import sensormodels as sm
from conftest import real, shared
from sensormodels.io.landmarks import LandmarkLog, read_mrclam, read_plaza
from sensormodels.localization.landmark_tracking import calibrate, track
from sensormodels.models.landmark import predict
from sensormodels.models.landmark_epochs import (
    disagreeing_landmarks,
    epoch_nis,
    fit_from_epochs,
)
from sensormodels.triangulation import locate

BEACONS = sm.LandmarkMap.from_arrays([[-10, -10], [12, -9], [11, 10], [-9, 11]], ids=[0, 1, 5, 6])


def test_a_calibrated_range_is_scored_about_scale_times_distance_plus_bias():
    p = sm.LandmarkParams(0.3, kind="range", range_scale=1.07, range_bias=0.2)
    pose = np.array([[1.0, 2.0, 0.4]])
    d = np.hypot(*(BEACONS.xy - pose[0, :2]).T)
    z = np.array([7.0, 15.0, 16.0, 11.0])
    f = np.column_stack([z, np.full((4, 2), np.nan), np.arange(4)])
    want = stats.norm.logpdf(z, 1.07 * d + 0.2, 0.3).sum()
    assert p.bind(BEACONS).log_likelihood(f, pose)[0] == pytest.approx(want, abs=1e-10)


def test_fit_with_calibrate_recovers_scale_and_bias_and_sampling_inverts_them():
    rng = np.random.default_rng(5)
    truth = sm.LandmarkParams(0.2, kind="range", range_scale=1.05, range_bias=-0.3)
    poses = np.column_stack([rng.uniform(-8, 8, (2000, 2)), rng.uniform(-3, 3, 2000)])
    z = truth.bind(BEACONS).sample(poses, rng).reshape(-1, 4)
    fit = sm.LandmarkParams.fit(
        z, np.repeat(poses, 4, axis=0), BEACONS, kind="range", calibrate=True
    ).params
    assert fit.range_scale == pytest.approx(1.05, abs=0.003)
    assert fit.range_bias == pytest.approx(-0.3, abs=0.03)
    assert fit.sigma_range == pytest.approx(0.2, rel=0.03)
    # Table 6.5 on a calibrated range-bearing sensor: the true distance is (r - bias) / scale.
    rb = sm.LandmarkParams(0.05, 0.01, range_scale=1.05, range_bias=-0.3).bind(BEACONS)
    drawn = rb.sample_poses(np.array([10.0, 0.2, 0.0, 2.0]), 20_000, rng=6)
    r_hat, _ = predict(BEACONS, drawn, np.full(len(drawn), 2))
    assert np.mean(r_hat) == pytest.approx((10.0 + 0.3) / 1.05, abs=0.005)


def test_calibration_bad_input_is_named():
    with pytest.raises(sm.InvalidArgumentError, match="range_scale"):
        sm.LandmarkParams(0.1, range_scale=0.0)
    with pytest.raises(sm.InvalidArgumentError, match="range_bias"):
        sm.LandmarkParams(0.1, range_bias=np.nan)
    f = np.array([[5.0, np.nan, np.nan, 0.0]] * 3)
    with pytest.raises(sm.InvalidArgumentError, match="two or more distances"):
        sm.LandmarkParams.fit(f, np.zeros((3, 3)), BEACONS, kind="range", calibrate=True)


def _seen(pose: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = xy - pose[:2]
    return np.hypot(*d.T), sm.wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[2])


def test_locate_is_exact_without_noise_and_its_covariance_matches_monte_carlo():
    pose = np.array([0.7, -1.2, 2.5])
    r, phi = _seen(pose, BEACONS.xy[:2])
    assert locate(BEACONS.xy[:2], r, phi).estimate == pytest.approx(pose, abs=1e-9)
    rng = np.random.default_rng(7)
    r, phi = _seen(pose, BEACONS.xy)
    fix = locate(BEACONS.xy, r, phi, 0.1, 0.01)
    draws = np.array(
        [
            locate(
                BEACONS.xy, r + rng.normal(0, 0.1, 4), phi + rng.normal(0, 0.01, 4), 0.1, 0.01
            ).estimate
            for _ in range(1500)
        ]
    )
    assert np.sqrt(np.diag(np.cov(draws.T))) == pytest.approx(
        np.sqrt(np.diag(fix.covariance)), rel=0.1
    )
    one = locate(BEACONS.xy[:2], r[:2], phi[:2])
    assert one.degenerate is None
    same = locate(np.array([[1.0, 1.0], [1.0, 1.0]]), [2.0, 2.0], [0.1, 0.1])
    assert same.degenerate is not None


def _epochs(sigmas: tuple[float, float], n: int, rng: np.random.Generator, lm: sm.LandmarkMap):
    """n epochs of 2-4 range-bearing features from random poses, with the given noise."""
    feats, epochs = [], []
    for _ in range(n):
        pose = np.array([*rng.uniform(-4, 4, 2), rng.uniform(-np.pi, np.pi)])
        rows = rng.choice(len(lm), int(rng.integers(2, 5)), replace=False)
        r, phi = _seen(pose, lm.xy[rows])
        r = r + rng.normal(0, sigmas[0], len(rows))
        phi = phi + rng.normal(0, sigmas[1], len(rows))
        epochs.append(np.arange(len(feats), len(feats) + len(rows)))
        feats.extend(np.column_stack([r, phi, np.full(len(rows), np.nan), rows]))
    return np.array(feats), epochs


def test_the_pose_free_fit_recovers_both_sigmas_and_the_nis_is_chi_square():
    rng = np.random.default_rng(8)
    lm = sm.LandmarkMap.from_arrays(rng.uniform(-8, 8, (12, 2)))
    features, epochs = _epochs((0.15, 0.01), 1500, rng, lm)
    fit = fit_from_epochs(lm, features, epochs)
    assert fit.converged
    assert fit.params.sigma_range == pytest.approx(0.15, rel=0.05)
    assert fit.params.sigma_bearing == pytest.approx(0.01, rel=0.05)
    held, held_epochs = _epochs((0.15, 0.01), 800, rng, lm)
    nis, dof = epoch_nis(lm, held, held_epochs, fit.params)
    assert np.sum(nis) / np.sum(dof) == pytest.approx(1.0, abs=0.08)
    assert np.mean(nis <= stats.chi2.ppf(0.9, dof)) == pytest.approx(0.9, abs=0.03)
    # A wrong barcode in some epochs: gross errors, left out and counted.
    bad = features.copy()
    bad[epochs[0][0], 3] = (bad[epochs[0][0], 3] + 1) % len(lm)
    assert fit_from_epochs(lm, bad, epochs).skipped >= 1


def test_the_audit_finds_the_landmark_the_map_misplaces():
    rng = np.random.default_rng(9)
    lm = sm.LandmarkMap.from_arrays(rng.uniform(-8, 8, (10, 2)))
    features, epochs = _epochs((0.05, 0.005), 600, rng, lm)
    assert disagreeing_landmarks(lm, features, epochs) == []
    moved = lm.xy.copy()
    moved[3] += [2.5, -1.5]
    wrong = sm.LandmarkMap.from_arrays(moved)
    assert disagreeing_landmarks(wrong, features, epochs) == [3]


def _circle_log(scale: float, steps: int, rng: np.random.Generator) -> LandmarkLog:
    """A robot driving circles among BEACONS at 0.2 m a step, each step one range (cycling
    through the beacons), the ranges scaled and with 0.3 m noise; ground truth kept."""
    turn = 0.2 / 8.0
    motions = np.tile([0.2 * np.cos(turn / 2), 0.2 * np.sin(turn / 2), turn], (steps, 1))
    start = np.array([8.0, 0.0, np.pi / 2])
    base = LandmarkLog(
        BEACONS, np.zeros(0), np.zeros((0, 4)), np.arange(1.0, steps + 1), motions, 0.0, "range"
    )
    truth = base.dead_reckoning(start)
    rows = np.arange(steps) % 4
    d = np.hypot(*(BEACONS.xy[rows] - truth[1:, :2]).T)
    z = scale * d + rng.normal(0, 0.3, steps)
    features = np.column_stack([z, np.full((steps, 2), np.nan), rows])
    gt = np.column_stack([np.arange(steps + 1.0), truth])
    return LandmarkLog(
        BEACONS, np.arange(1.0, steps + 1), features, base.motion_times, motions, 0.0, "range", gt
    )


def test_the_filter_tracks_and_learns_the_range_scale_without_ground_truth():
    rng = np.random.default_rng(10)
    log = _circle_log(1.06, 300, rng)
    start = log.ground_truth[0, 1:]
    right = sm.LandmarkParams(0.3, kind="range", range_scale=1.06)
    motion = sm.OdometryMotionModel(0.01, 0.01, 0.01, 0.01)
    run = track(log, right, motion, start, n_particles=300, rng=0)
    err = np.hypot(*(run.poses[:, :2] - log.ground_truth[:, 1:3]).T)
    assert np.sqrt(np.mean(err**2)) < 0.3
    wrong = track(log, sm.LandmarkParams(0.3, kind="range"), motion, start, n_particles=300, rng=0)
    assert run.log_evidence > wrong.log_evidence + 50
    learned = calibrate(
        log, sm.LandmarkParams(1.0, kind="range"), motion, start, n_particles=200, rounds=1
    )
    assert learned.params.range_scale == pytest.approx(1.06, abs=0.01)
    assert learned.log_evidence >= max(e for *_, e in learned.trace) - 1e-9


def test_dead_reckoning_chains_the_motions_and_epochs_group_equal_times():
    log = LandmarkLog(
        BEACONS,
        np.array([0.0, 1.0, 1.0, 2.0, 3.0, 3.0, 3.0]),
        np.zeros((7, 4)),
        np.arange(1.0, 5.0),
        np.tile([1.0, 0.0, np.pi / 2], (4, 1)),
        0.0,
        "range",
    )
    square = log.dead_reckoning([0.0, 0.0, 0.0])
    assert square[:, :2] == pytest.approx(
        np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float), abs=1e-12
    )
    assert [list(e) for e in log.epochs()] == [[1, 2], [4, 5, 6]]


def test_plaza_reader_sorts_the_ranges_and_counts_what_it_leaves_out(tmp_path):
    td = np.array([[2.0, 2, 0, 10.0], [1.0, 2, 1, 11.0], [3.0, 2, 9, 12.0], [4.0, 2, 5, np.nan]])
    tl = np.column_stack([BEACONS.ids, BEACONS.xy])
    gt = np.array([[0.0, 0, 0, 0], [5.0, 1, 0, 0]])
    dr = np.array([[5.0, 1.0, 0.0]])
    sio.savemat(tmp_path / "p.mat", {"TD": td, "TL": tl, "GT": gt, "DR": dr})
    log = read_plaza(tmp_path)
    assert list(log.times) == [1.0, 2.0]
    assert log.notes == {"unknown beacon": 1, "not a positive finite range": 1, "reordered": 1}
    assert list(log.features[:, 3]) == [1, 0]
    sio.savemat(tmp_path / "p.mat", {"TD": td[:, :3], "TL": tl, "GT": gt, "DR": dr})
    with pytest.raises(sm.FileFormatError, match="TD"):
        read_plaza(tmp_path / "p.mat")


def test_mrclam_reader_maps_barcodes_and_names_a_bad_line(tmp_path):
    (tmp_path / "Barcodes.dat").write_text("# subject barcode\n1 5\n6 72\n7 27\n")
    (tmp_path / "Landmark_Groundtruth.dat").write_text("6 1.0 2.0 0 0\n7 3.0 4.0 0 0\n")
    (tmp_path / "Robot1_Measurement.dat").write_text("2.0 27 1.5 0.1\n1.0 72 2.5 -0.2\n1.5 5 1 0\n")
    (tmp_path / "Robot1_Odometry.dat").write_text("0.0 1.0 0.0\n1.0 1.0 0.5\n2.0 0 0\n")
    log = read_mrclam(tmp_path, 1)
    assert list(log.features[:, 3]) == [0, 1]  # sorted by time: barcode 72 = subject 6 first
    assert log.notes["other robots"] == 1
    assert log.motions[0] == pytest.approx([1.0, 0.0, 0.0])
    assert log.motions[1] == pytest.approx([np.sin(0.5) / 0.5, (1 - np.cos(0.5)) / 0.5, 0.5])
    (tmp_path / "Robot1_Odometry.dat").write_text("0.0 1.0 0.0\n1.0 x 0.5\n")
    with pytest.raises(sm.FileFormatError, match="line 2"):
        read_mrclam(tmp_path, 1)


def test_the_real_plaza_log_reads_as_its_sources_say():
    log = read_plaza(real("landmarks", "plaza", "Plaza1_.mat"))
    assert len(log.landmarks) == 4 and len(log.times) == 3529 and len(log.motions) == 9657
    assert log.notes["reordered"] == 2
    # The dead reckoning from the first true pose: about 1.9 m RMS over the 1.86 km run.
    dead = log.dead_reckoning(log.ground_truth[0, 1:])
    rms = np.sqrt(np.mean(np.sum((dead[:, :2] - log.ground_truth[:, 1:3]) ** 2, axis=1)))
    assert 1.5 < rms < 2.5


def test_the_real_mrclam_map_disagrees_with_its_robots_on_two_landmarks():
    root = shared("landmarks", "utias-mrclam-dataset1")
    log = read_mrclam(root, 1)
    assert log.notes["other robots"] == 952
    bad = disagreeing_landmarks(log.landmarks, log.features, log.epochs())
    assert sorted(int(log.landmarks.ids[b]) for b in bad) == [11, 17]
