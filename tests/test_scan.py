"""LaserScan and the REP-117 classification of readings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sensormodels as sm
from sensormodels import BeamClass


def test_classify_rep117_and_legacy_codes():
    r = [1.0, np.nan, np.inf, -np.inf, 0.01, 5.6, 7.0, 0.02]
    got = sm.classify(r, range_min=0.02, range_max=5.6)
    assert list(got) == [
        BeamClass.VALID,
        BeamClass.INVALID,
        BeamClass.NO_RETURN,
        BeamClass.TOO_CLOSE,
        BeamClass.INVALID,
        BeamClass.NO_RETURN,
        BeamClass.NO_RETURN,
        BeamClass.VALID,
    ]


def test_laser_scan_angles_and_validation():
    scan = sm.LaserScan(ranges=[1, 2, 3], angle_min=-0.1, angle_increment=0.1, range_max=10)
    np.testing.assert_allclose(scan.angles, [-0.1, 0.0, 0.1])
    assert scan.angle_max == pytest.approx(0.1) and len(scan) == 3
    with pytest.raises(sm.InvalidArgumentError, match="range_min, range_max"):
        sm.LaserScan(ranges=[1.0], angle_min=0, angle_increment=0.1, range_min=5, range_max=1)
    with pytest.raises(sm.ShapeError, match="intensities: 2 values for 3 ranges"):
        sm.LaserScan(ranges=[1, 2, 3], angle_min=0, angle_increment=0.1, intensities=[1, 2])
    with pytest.raises(sm.ShapeError, match="ranges: expected a 1-D array"):
        sm.LaserScan(ranges=[[1, 2]], angle_min=0, angle_increment=0.1)


def test_scan_whose_ranges_do_not_match_its_angles():
    with pytest.raises(sm.ShapeError, match="ranges: 3 ranges for 2 angles"):
        sm.LaserScan.from_angles([1, 2, 3], [0.0, 0.1])
    scan = sm.LaserScan.from_angles([1, 2], [0.5, 0.7], range_max=4.0)
    assert scan.angle_increment == pytest.approx(0.2) and scan.range_max == 4.0


def test_odometry_that_never_moves_is_reported_absent(intel_log):
    assert intel_log.odometry_status() == "present"
    # ODOM lines that only repeat the corrected pose: the odometry stands still while the
    # robot drives.
    frozen = dataclasses.replace(
        intel_log, odometry_start=intel_log.poses.copy(), odometry_end=intel_log.poses.copy()
    )
    assert frozen.odometry_status() == "absent"
    assert dataclasses.replace(
        intel_log, odometry_start=None, odometry_end=None
    ).odometry_status() == ("absent")
    # A robot that stands still most of the time is not absent odometry.
    parked = dataclasses.replace(frozen, poses=np.repeat(intel_log.poses[:1], len(intel_log), 0))
    assert parked.odometry_status() == "present"
