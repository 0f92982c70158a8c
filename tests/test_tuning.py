"""``tune``: the laser and motion models learned from scans and odometry alone, against what
``fit`` learns from the corrected poses, and the inputs it refuses."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA
from sensormodels import learning
from sensormodels.cli import main
from sensormodels.geometry import compose
from sensormodels.io.amcl import parameter_document
from sensormodels.matching import refined, refiner
from sensormodels.models.motion_odometry import OdometryMotionModel
from sensormodels.tuning import (
    TuneRound,
    combined,
    jumped,
    lost,
    nav2_steps,
    reversed_steps,
    settled,
    tune,
)


@pytest.fixture(scope="module")
def intel(intel_log):
    return intel_log, sm.build_map(intel_log, 0.05).grid


def _matched(log: sm.ScanLog, grid: sm.OccupancyGrid) -> np.ndarray:
    """The log's poses each moved to the map's mode by the matcher tune refines its own poses
    with: the corrected (GMapping) poses without their own errors (the benchmark's relations put
    them at 3.1 cm median, matched at 1.5 cm; docs/tune.md)."""
    matcher = refiner(grid, log.range_max)
    return np.array(
        [refined(matcher, log.scan(k), log.poses[k], log.sensor_pose) for k in range(len(log))]
    )


def _fit(log: sm.ScanLog, grid: sm.OccupancyGrid, poses: np.ndarray):
    """fit's beam model (the even scans) and alphas at ``poses``."""
    data = learning.beam_data(replace(log, poses=poses), grid, np.arange(0, len(log), 2))
    laser = sm.BeamParams.fit(data.z, data.z_exp, log.range_max).params
    return laser, learning.fit_motion(log, poses)[0].params.document()


def test_tune_without_poses_learns_what_fit_learns_with_them(intel):
    log, grid = intel
    # The poses are taken away: tune sees the scans and the raw odometry only.
    blind = replace(log, poses=None, pose_kind=None)
    tuning = tune(blind, grid, "beam", initial_pose=log.poses[0], rounds=3)
    learned = tuning.laser
    # #17's tolerances (weights 0.02, sigma_hit 10 %, alphas 25 %) against fit at the corrected
    # poses matched to the map. At the corrected poses themselves fit's own numbers move by
    # more than that (alpha1 +44 %, alpha3 +17 %), and tune's distance from them is that move
    # (docs/tune.md, over seeds): checked more loosely below.
    laser, alphas = _fit(log, grid, _matched(log, grid))
    for weight in ("z_hit", "z_short", "z_max", "z_rand"):
        assert getattr(learned, weight) == pytest.approx(getattr(laser, weight), abs=0.02)
    assert learned.sigma_hit == pytest.approx(laser.sigma_hit, rel=0.1)
    for name, value in tuning.motion.document().items():
        assert value == pytest.approx(alphas[name], rel=0.25)
    # fit at the corrected poses, on the even scans; both scored on the odd ones.
    fitted, alphas = _fit(log, grid, log.poses)
    for weight in ("z_hit", "z_short", "z_max", "z_rand"):
        assert getattr(learned, weight) == pytest.approx(getattr(fitted, weight), abs=0.03)
    assert learned.sigma_hit == pytest.approx(fitted.sigma_hit, rel=0.15)
    for name in ("alpha2", "alpha4"):
        assert tuning.motion.document()[name] == pytest.approx(alphas[name], rel=0.25)
    test = learning.beam_data(log, grid, np.arange(1, len(log), 2))
    tuned, own = (m.logpdf(test.z, test.z_exp).mean() for m in (learned, fitted))
    assert tuned > own - 0.01
    # The rounds track most of the log.
    assert all(r.tracked_share > 0.5 for r in tuning.rounds)
    # Tracked poses are the map's: within a few cm of the corrected ones where confident.
    ok = tuning.confident
    off = np.hypot(*(tuning.tracked.poses[ok, :2] - log.poses[tuning.scans[ok], :2]).T)
    assert np.median(off) < 0.05


def test_steps_of_a_re_anchored_log_compose_its_motions():
    # The corrected CARMEN logs re-anchor odometry at every scan: each scan's motion runs from
    # an anchor of its own (here far apart), so a step is the composition of its scans' motions.
    nan = np.full(3, np.nan)
    start = np.array([nan, [0.0, 0.0, 0.0], [10.0, 10.0, np.pi / 2]])
    end = np.array([[5.0, 5.0, 1.0], [0.15, 0.0, 0.0], [10.0, 10.15, np.pi / 2]])
    log = sm.ScanLog(
        ranges=np.ones((3, 2)),
        angle_min=0.0,
        angle_increment=0.1,
        range_min=0.1,
        range_max=20.0,
        stamps=np.arange(3.0),
        odometry_start=start,
        odometry_end=end,
    )
    steps = nav2_steps(log)  # nav2's 0.25 m: one step, from scan 0 to scan 2
    assert len(steps) == 2
    assert steps.odometry_motion()[1] == pytest.approx([0.3, 0.0, 0.0], abs=1e-12)


def test_reversed_steps_drive_each_step_back():
    log = nav2_steps(_driving_log())
    back = reversed_steps(log)
    assert np.array_equal(back.stamps, log.stamps[::-1])
    ahead, behind = log.odometry_motion(), back.odometry_motion()
    assert np.isnan(behind[0]).all()
    for k in range(1, len(log)):
        # Step k forward, then the reversed log's step out of scan k: back where it began.
        there_and_back = compose(ahead[k], behind[len(log) - k])
        assert there_and_back == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def _driving_log() -> sm.ScanLog:
    """A robot driving an arc, 0.3 m and 0.05 rad a scan, its odometry in one frame."""
    n = 12
    pose = np.zeros((n, 3))
    for k in range(1, n):
        pose[k] = compose(pose[k - 1], [0.3, 0.0, 0.05])
    return sm.ScanLog(
        ranges=np.ones((n, 2)),
        angle_min=0.0,
        angle_increment=0.1,
        range_min=0.1,
        range_max=20.0,
        stamps=np.arange(float(n)),
        odometry_start=np.vstack([np.full((1, 3), np.nan), pose[:-1]]),
        odometry_end=pose,
        poses=pose,
    )


def test_a_pass_settles_after_its_last_jump():
    log = nav2_steps(_driving_log())
    poses = log.poses.copy()
    # The first three steps at a wrong place, facing backwards, following the odometry; then
    # the filter leaves it for the right one.
    moves = log.odometry_motion()
    poses[0] = [5.0, 5.0, np.pi]
    for k in (1, 2):
        poses[k] = compose(poses[k - 1], moves[k])
    jumps = jumped(poses, moves)
    assert np.flatnonzero(jumps).tolist() == [3]
    confident = np.ones(len(log), dtype=bool)
    assert settled(confident, jumps, run=5) == 3
    assert settled(confident, run=5) == 0


def test_two_passes_that_disagree_where_both_are_confident_are_neither():
    n = 4
    ahead_poses, behind_poses = np.zeros((n, 3)), np.zeros((n, 3))
    behind_poses[1] = [2.0, 0.0, 0.0]  # both confident, 2 m apart
    behind_poses[2] = [0.05, 0.0, 0.01]  # both confident, the same place
    behind_poses[3] = [1.0, 1.0, 0.0]  # only the backward pass is confident
    yes = np.ones(n, dtype=bool)
    ahead = (ahead_poses, np.array([True, True, True, False]), yes)
    behind = (behind_poses, np.array([False, True, True, True]), yes)
    poses, confident, fits = combined(ahead, behind)
    assert confident.tolist() == [True, False, True, True]
    # Fitting the map at two places is no fit: the last one's passes both fit, 1.4 m apart.
    assert fits.tolist() == [True, False, True, False]
    assert poses[2] == pytest.approx(ahead_poses[2])
    assert poses[3] == pytest.approx(behind_poses[3])


def test_tune_refuses_a_recording_without_odometry(tmp_path, capsys):
    log = sm.read_log(DATA / "bags" / "laser_scan_matcher_demo.bag")
    with pytest.raises(sm.InvalidArgumentError, match="no odometry"):
        nav2_steps(log)
    grid = tmp_path / "m.yaml"
    assert (
        main(["map", "build", str(DATA / "carmen" / "intel-corrected.log.gz"), "--out", str(grid)])
        == 0
    )
    capsys.readouterr()
    bag = str(DATA / "bags" / "laser_scan_matcher_demo.bag")
    assert main(["tune", bag, "--map", str(grid)]) == 2
    assert "no odometry" in capsys.readouterr().err
    assert main(["tune", bag, "--map", str(grid), "--topic", "/laser"]) == 2
    assert "its LaserScan topics: ['/scan']" in capsys.readouterr().err


def test_tune_refuses_a_map_it_cannot_decode(tmp_path, capsys):
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    (tmp_path / "m.pgm").write_bytes(b"P5\n10 10\n255\nshort")
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["tune", log, "--map", str(tmp_path / "m.yaml")]) == 3  # a data error
    assert "cannot decode map image" in capsys.readouterr().err


def test_tune_writes_the_file_and_reports_its_rounds(intel, tmp_path, capsys):
    log, _ = intel
    out = tmp_path / "amcl.yaml"
    grid = tmp_path / "m.yaml"
    source = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["map", "build", source, "--out", str(grid)]) == 0
    capsys.readouterr()
    pose = [str(v) for v in log.poses[0]]
    args = ["tune", source, "--map", str(grid), "--initial-pose", *pose, "--rounds", "2"]
    assert main([*args, "--blend-seeds", "1", "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["laser_model_type"] == "likelihood_field"  # nav2's own
    assert 1 <= len(report["rounds"]) <= 2
    for r in report["rounds"]:
        assert set(r) == {"params", "held_out_log_likelihood_per_beam", "tracked_share"}
        assert {"z_hit", "z_rand", "sigma_hit", "alpha1", "alpha4"} <= set(r["params"])
    names = {"z_hit", "z_rand", "sigma_hit", "laser_likelihood_max_dist"}
    assert names | {f"alpha{k}" for k in range(1, 5)} <= set(report["params"])
    # The blend chosen is one tried, and the file holds exactly the reported numbers.
    sharpness = report["nav2"]["sharpness"]
    # The alphas' share: the smallest on the learned laser's row whose median share of scans
    # followed within 0.2 m is 0.95 of the row's best; then the laser's share alike at it.
    med = {(c["laser"], c["alphas"]): np.median(c["within"]) for c in sharpness["candidates"]}
    row = {s: v for (t, s), v in med.items() if t == 1.0}
    column = {t: v for (t, s), v in med.items() if s == sharpness["alphas"]}
    assert sorted(row) == [0.25, 0.5, 0.75, 0.9, 1.0] and len(column) == 5
    assert sharpness["alphas"] == min(s for s, v in row.items() if v >= 0.95 * max(row.values()))
    assert sharpness["laser"] == min(
        t for t, v in column.items() if v >= 0.95 * max(column.values())
    )
    written = parameter_document(out)
    assert written["laser_model_type"] == report["params"].pop("laser_model_type")
    for key, value in report["params"].items():
        assert written[key] == pytest.approx(value, rel=1e-9)
    assert main([*args, "--blend-seeds", "-1"]) == 2
    assert "--blend-seeds: -1" in capsys.readouterr().err


def test_a_round_tracking_far_less_than_the_best_has_lost_the_robot():
    def rounds(*shares):
        return [
            TuneRound(
                sm.BeamParams(0.7, 0.1, 0.1, 0.1, 0.05, 1.0, 10.0), OdometryMotionModel(), 0.0, s
            )
            for s in shares
        ]

    steps = np.zeros(100, dtype=bool)
    steps[:50] = True  # 50 % of the steps confident
    assert not lost(steps, rounds())
    assert not lost(steps, rounds(0.6, 0.55))  # 0.5 >= 0.75 * 0.6
    assert lost(steps, rounds(0.84, 0.6))  # 0.5 < 0.75 * 0.84 (FR079's round 2)
    assert lost(steps[:19], rounds())  # 19 confident steps: too few to learn from
