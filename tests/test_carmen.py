"""CARMEN logs: counts, geometry, no-return codes, corrected poses and raw odometry."""

from __future__ import annotations

import dataclasses
import gzip

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA, real
from sensormodels.io.carmen import infer_geometry, infer_no_return_code, jittered_codes

# (file, scans, beams, no-return code, degrees per beam) from ../shared/data/SOURCES.md.
LOGS = [
    ("intel-corrected.log.gz", 910, 180, 81.83, 1.0),
    ("freiburg-079-corrected.log.gz", 4791, 360, 81.91, 0.5),
    ("aces-corrected.log.gz", 440, 180, 50.0, 1.0),
    ("csail-corrected.log.gz", 406, 361, 81.91, 0.5),
]


@pytest.mark.parametrize(("name", "scans", "beams", "code", "step"), LOGS)
def test_every_shared_log_reads_with_the_right_counts(name, scans, beams, code, step):
    log = sm.read_log(real("carmen", name))
    assert (len(log), log.beams) == (scans, beams)
    assert log.range_max == code
    assert np.degrees(log.angle_increment) == pytest.approx(step)
    assert np.degrees(log.angle_min) == pytest.approx(-90.0)
    assert np.degrees(log.angles[-1]) == pytest.approx(90.0 if beams % 2 else 90.0 - step)
    assert not (log.ranges >= code).any() or np.isinf(log.ranges[log.ranges >= code]).all()
    assert log.pose_kind == "corrected"
    assert log.skipped == {"NEFF": scans}


def test_embedded_intel_log(intel_log):
    assert (len(intel_log), intel_log.beams) == (910, 180)
    raw = np.concatenate(
        [
            np.array(line.split()[2:182], dtype=float)
            for line in gzip.open(DATA / "carmen" / "intel-corrected.log.gz", "rt")
            if line.startswith("FLASER")
        ]
    )
    # Exactly the readings at the 81.83 m code became +inf; nothing else changed.
    assert np.isinf(intel_log.ranges).sum() == (raw == 81.83).sum() > 0
    finite = np.isfinite(intel_log.ranges.ravel())
    np.testing.assert_array_equal(intel_log.ranges.ravel()[finite], raw[finite])


def _records(path):
    """(kind, fields) of the FLASER and ODOM lines, in file order: an independent parse."""
    with gzip.open(path, "rt") as f:
        return [line.split() for line in f if line.split()[:1] in (["FLASER"], ["ODOM"])]


def test_corrected_poses_and_raw_odometry_on_the_data(intel_log):
    records = _records(DATA / "carmen" / "intel-corrected.log.gz")
    lasers = [i for i, r in enumerate(records) if r[0] == "FLASER"]
    zero_stamps = 0
    for t, i in enumerate(lasers):
        flaser = records[i]
        n = int(flaser[1])
        corrected = np.array(flaser[2 + n : 5 + n], dtype=float)
        np.testing.assert_array_equal(intel_log.poses[t], corrected)
        before, after = records[i - 1], records[i + 1]
        # The ODOM just before shares the scan's timestamp and is the motion's end.
        assert before[0] == "ODOM" and before[7] == flaser[2 + n + 6]
        np.testing.assert_array_equal(intel_log.odometry_end[t], np.array(before[1:4], dtype=float))
        # An ODOM right after re-anchors odometry at the corrected pose ...
        assert after[0] == "ODOM"
        np.testing.assert_array_equal(np.array(after[1:4], dtype=float), corrected)
        zero_stamps += float(after[7]) == 0.0
        # ... and is where the next scan's raw motion starts.
        if t + 1 < len(lasers):
            np.testing.assert_array_equal(intel_log.odometry_start[t + 1], corrected)
    # ... with timestamp 0, except for 69 anchors whose timestamps are garbage (1.08499e-42, ...).
    assert zero_stamps == 910 - 69
    assert np.isnan(intel_log.odometry_start[0]).all()
    raw = intel_log.odometry_motion()[1:]
    corrected_motion = sm.relative(intel_log.poses[:-1], intel_log.poses[1:])
    # The raw motion is odometry, not the corrected motion in disguise: close, never equal.
    differs = np.abs(raw - corrected_motion).max(axis=1) > 1e-6
    assert differs.mean() > 0.95
    assert np.median(np.abs(raw[:, :2] - corrected_motion[:, :2])) < 0.1


def test_fov_inference_and_override(tmp_path):
    assert infer_geometry(180) == pytest.approx((-np.pi / 2, np.pi / 180))
    assert infer_geometry(181) == pytest.approx((-np.pi / 2, np.pi / 180))
    assert infer_geometry(361) == pytest.approx((-np.pi / 2, np.pi / 360))
    assert infer_geometry(360) == pytest.approx((-np.pi / 2, np.pi / 360))
    path = tmp_path / "a.log"
    path.write_text("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 1.5 host 1.5\n")
    log = sm.read_log(path, field_of_view=np.pi / 2)
    assert log.angle_increment == pytest.approx(np.pi / 4) and log.angle_min == pytest.approx(
        -np.pi / 4
    )


def test_no_return_threshold_option(tmp_path):
    path = tmp_path / "a.log"
    path.write_text("".join(f"FLASER 2 1.0 {7.5 + i} 0 0 0 0 0 0 {i} h {i}\n" for i in range(3)))
    log = sm.read_log(path, no_return_range=8.0)
    assert np.isinf(log.ranges[:, 1]).tolist() == [False, True, True]
    assert log.range_max == 8.0


def test_param_offset_robotlaser_and_skipped_records(tmp_path):
    path = tmp_path / "b.log"
    ranges = " ".join(["2.0"] * 5)
    path.write_text(
        "PARAM robot_frontlaser_offset 0.25 host 0\n"
        "SYNC 1 2 3\n"
        f"ROBOTLASER1 0 -1.0 2.0 0.5 8.0 0.01 0 5 {ranges} 0 "
        "1.1 0.1 0.5 1.0 0.0 0.5 0 0 0 0 0 3.5 host 3.5\n"
        "FLASER 2 1.0 1.0 0 0 0 0 0 0 4.0 host 4.0\n"
    )
    log = sm.read_log(path)  # ROBOTLASER1 has a field of view and a laser pose: preferred
    assert log.beams == 5 and log.angle_min == -1.0 and log.angle_increment == pytest.approx(0.5)
    # Laser at (1.1, 0.1, 0.5) on a robot at (1.0, 0.0, 0.5): mounting pose in the robot frame.
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(
        log.sensor_pose, [c * 0.1 + s * 0.1, -s * 0.1 + c * 0.1, 0.0], atol=1e-12
    )
    assert log.skipped == {"SYNC": 1, "FLASER": 1}
    flaser = sm.read_log(path, message="FLASER")
    # A FLASER's pose is the laser's own (the PARAM offset is in it): identity mount by default.
    np.testing.assert_allclose(flaser.sensor_pose, [0.0, 0.0, 0.0])
    moved = sm.read_log(path, message="FLASER", laser_offset=0.25)
    np.testing.assert_allclose(moved.sensor_pose, [0.25, 0.0, 0.0])
    assert flaser.pose_kind == "odometry"


def _flaser(laser: tuple[float, float, float], robot: tuple[float, float, float], t: float) -> str:
    return f"FLASER 2 1.0 2.0 {' '.join(map(str, laser + robot))} {t} h {t}\n"


def test_a_flaser_log_holding_its_laser_at_one_place_on_the_robot_reads_the_robots_poses(
    tmp_path,
):
    # The laser 0.1 m behind the robot, at headings 0 and pi / 2 (the raw FR079 log's layout).
    path = tmp_path / "a.log"
    path.write_text(
        _flaser((0.9, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
        + _flaser((2.0, 0.9, np.pi / 2), (2.0, 1.0, np.pi / 2), 2.0)
    )
    log = sm.read_log(path)
    np.testing.assert_allclose(log.poses, [[1.0, 0.0, 0.0], [2.0, 1.0, np.pi / 2]])
    np.testing.assert_allclose(log.sensor_pose, [-0.1, 0.0, 0.0], atol=1e-12)
    # Given an offset, the laser's poses and that mount, as before.
    given = sm.read_log(path, laser_offset=0.0)
    np.testing.assert_allclose(given.poses[:, :2], [[0.9, 0.0], [2.0, 0.9]])
    np.testing.assert_allclose(given.sensor_pose, 0.0)
    # Not one place (the second record's laser 0.2 m behind): the laser's poses.
    path.write_text(
        _flaser((0.9, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
        + _flaser((2.0, 0.8, np.pi / 2), (2.0, 1.0, np.pi / 2), 2.0)
    )
    loose = sm.read_log(path)
    np.testing.assert_allclose(loose.poses[:, :2], [[0.9, 0.0], [2.0, 0.8]])
    np.testing.assert_allclose(loose.sensor_pose, 0.0)


def test_the_raw_fr079_log_puts_its_laser_where_its_records_do():
    raw = sm.read_log(real("slam-benchmark", "fr079.clf.gz"))
    np.testing.assert_allclose(raw.sensor_pose, [-0.04, 0.0, 0.0])
    with gzip.open(real("slam-benchmark", "fr079.clf.gz"), "rt") as f:
        first = next(line.split() for line in f if line.startswith("FLASER"))
    laser = np.array(first[2 + 360 : 2 + 363], dtype=float)
    np.testing.assert_allclose(sm.compose(raw.poses[0], raw.sensor_pose), laser, atol=2e-6)
    # Its corrected log writes the laser's pose: carried to the raw log's robot, the same laser.
    from sensormodels.scan import key_to_raw, raw_robot_poses

    corrected = sm.read_log(real("carmen", "freiburg-079-corrected.log.gz"))
    keys = key_to_raw(corrected, raw)
    robot = raw_robot_poses(corrected, raw)
    back = sm.relative(corrected.poses, sm.compose(robot, raw.sensor_pose))
    np.testing.assert_allclose(back, 0.0, atol=1e-9)
    assert np.hypot(*(robot - corrected.poses)[keys >= 0, :2].T) == pytest.approx(0.04)


@pytest.mark.parametrize(
    ("line", "match"),
    [
        (
            "FLASER 180 1.0 2.0 3.0\n",
            r"a.log, line 2: FLASER record with 180 readings needs at least 189 fields, got 5",
        ),
        ("FLASER x 1.0\n", r"line 2: beam count 'x'"),
        # A negative count read the pose from the readings.
        ("FLASER -2 1 2 3 4 5 6 7 8 9 h 1\n", r"line 2: beam count '-2': expected an integer >= 0"),
        (
            "ROBOTLASER1 0 -1.57 3.14 0.01 80 0.1 0 -3 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 h 1\n",
            r"line 2: beam count '-3'",
        ),
        ("FLASER 1 abc 0 0 0 0 0 0 1 h 1\n", "line 2: FLASER: expected numbers"),
        ("ODOM 1 2\n", r"line 2: ODOM record needs at least 8 fields, got 3"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path, line, match):
    path = tmp_path / "a.log"
    path.write_text("# comment\n" + line)
    with pytest.raises(sm.FileFormatError, match=match):
        sm.read_log(path)


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_a_damaged_gzip_stream_names_the_file(tmp_path, damage):
    packed = bytearray(gzip.compress(b"FLASER 3 1 1 1 0 0 0 0 0 0 1.0 host 1.0\n" * 1000))
    if damage == "truncated":
        packed = packed[: len(packed) // 2]
    else:  # a deflate block's bits changed: zlib.error, not OSError
        packed[30] ^= 0xFF
        packed[40] ^= 0xFF
    path = tmp_path / "damaged.log.gz"
    path.write_bytes(bytes(packed))
    with pytest.raises(sm.FileFormatError, match=r"damaged.log.gz: cannot read after line"):
        sm.read_log(path)


def test_log_without_lasers(tmp_path):
    path = tmp_path / "a.log"
    path.write_text("ODOM 0 0 0 0 0 0 1 h 1\n")
    with pytest.raises(sm.FileFormatError, match="no ROBOTLASER1 or FLASER records"):
        sm.read_log(path)


def test_jittered_no_return_codes_are_found_beside_the_code():
    gen = np.random.default_rng(0)
    # Real readings over 0-60 m at the laser's 1 cm, a far wall at 45 m spread over its
    # centimetres, the code 51.15 and two jittered codes beside it.
    real = np.round(gen.uniform(0.0, 60.0, 200_000), 2)
    wall = np.round(gen.normal(45.0, 0.02, 3_000), 2)
    codes = np.r_[np.full(5_000, 51.15), np.full(300, 51.14), np.full(200, 50.0)]
    ranges = np.concatenate([real, wall, codes])
    code = infer_no_return_code(ranges)
    assert code == 51.15
    finite = ranges[ranges < code]
    assert sorted(jittered_codes(finite, code)) == [50.0, 51.14]
    # Without jitter nothing else is taken: a wall is not a code.
    clean = np.concatenate([real, wall, np.full(5_000, 51.15)])
    assert jittered_codes(clean[clean < 51.15], 51.15) == []
    assert jittered_codes(wall, 45.0) == []


def test_odom_velocities_are_read_and_make_velocity_controls(tmp_path):
    """tv, rv of the last ODOM before each scan (an anchor repeats the pose, not a reading of
    the velocities); controls are the mean of two scans' velocities over their stamps."""
    path = tmp_path / "v.log"
    path.write_text(
        "ODOM 0 0 0 0.2 0.1 0 0.0 h 0\n"
        "FLASER 2 1.0 2.0 0 0 0 0 0 0 1.0 h 1.0\n"
        "ODOM 0 0 0 9 9 0 0 h 0\n"  # the anchor: the FLASER's pose
        "ODOM 0.1 0 0 0.4 0.3 0 1.1 h 1.1\n"
        "FLASER 2 1.0 2.0 0.1 0 0 0.1 0 0 1.25 h 1.25\n"
        "FLASER 2 1.0 2.0 0.1 0 0 0.1 0 0 5.0 h 5.0\n"
    )
    log = sm.read_log(path)
    np.testing.assert_array_equal(log.velocities, [[0.2, 0.1], [0.4, 0.3], [0.4, 0.3]])
    assert log.velocity_status() == "present"
    controls = log.velocity_controls()
    assert np.isnan(controls[0]).all()
    np.testing.assert_allclose(controls[1], [0.3, 0.2, 0.25])
    assert np.isnan(controls[2]).all()  # 3.75 s between the scans: more than max_dt
    np.testing.assert_allclose(log.velocity_controls(max_dt=4.0)[2], [0.4, 0.3, 3.75])
    assert log.select([0, 1]).velocity_controls()[1, 2] == pytest.approx(0.25)


def test_logs_writing_zero_velocities_say_so(intel_log):
    # The corrected CARMEN logs write tv = rv = 0 on every ODOM.
    assert intel_log.velocity_status() == "absent"
    with pytest.raises(sm.InvalidArgumentError, match="reports no velocities"):
        dataclasses.replace(intel_log, velocities=None).velocity_controls()


def test_the_raw_fr079_velocities_drive_the_velocity_motion_model():
    """The FR079 benchmark log reports tv in m/s but rv in units 1/479 of rad/s (fitted against
    the corrected poses); calibrated, the velocity model tracks its first 600 scans."""
    from sensormodels.evaluation.localization import run_localization
    from sensormodels.learning import fit_velocity_scale
    from sensormodels.mapping import build_map
    from sensormodels.scan import with_poses_of

    raw = sm.read_log(real("slam-benchmark", "fr079.clf.gz"))
    corrected = sm.read_log(real("carmen", "freiburg-079-corrected.log.gz"))
    log = with_poses_of(raw, corrected)
    assert raw.velocity_status() == "present"
    k_v, k_w = fit_velocity_scale(log)
    assert k_v == pytest.approx(1.0, abs=0.02) and 400 < k_w < 560
    part = dataclasses.replace(log, velocities=log.velocities * [k_v, k_w]).select(range(600))
    grid = build_map(corrected, 0.05).grid
    info, _ = run_localization(part, grid, particles=2000, velocity=sm.VelocityMotionModel())
    assert info["converged"] and info["rmse_m"] < 0.1
