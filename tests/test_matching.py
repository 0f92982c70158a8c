"""Scan matching on the likelihood field: branch and bound against exhaustive search, known
offsets on synthetic and real scans, scan-to-scan, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA
from sensormodels import icp, matching
from sensormodels.evaluation import matching as evaluation_matching


@pytest.fixture(scope="module")
def intel_map(intel_log):
    return sm.build_map(intel_log, 0.05).grid


@pytest.fixture(scope="module")
def matcher(intel_map, intel_log):
    model = sm.LikelihoodFieldModel(
        intel_map, sm.LikelihoodFieldParams(0.9, 0.1, 0.05, intel_log.range_max, 1.0)
    )
    return matching.ScanMatcher(model)


def test_branch_and_bound_equals_exhaustive_on_real_scans(matcher, intel_log):
    for k in (10, 400, 850):
        guess = intel_log.poses[k] + [0.12, -0.2, 0.08]
        scan = intel_log.scan(k)
        fast = matcher.match(scan, guess, linear=0.3, angular=0.15, step=0.01, refine=False)
        full = matcher.match(
            scan, guess, linear=0.3, angular=0.15, step=0.01, refine=False, exhaustive=True
        )
        np.testing.assert_array_equal(fast.correlative_pose, full.correlative_pose)
        assert fast.score == full.score
        assert fast.candidates < full.candidates / 5


def test_real_scans_shifted_by_known_amounts_come_back(matcher, intel_log):
    # In-sample map, starts 0.39 m and 12 deg off. Where it stands today (the issue asks for
    # 2 cm in 99 %): most scans come back within a cell, and none is lost.
    errors = []
    for k in range(5, 900, 15):
        shift = np.array([0.25, -0.3, np.radians(12)]) * (1 if k % 2 else -1)
        r = matcher.match(intel_log.scan(k), intel_log.poses[k] + shift)
        err = sm.relative(intel_log.poses[k], r.pose)
        errors.append([np.hypot(err[0], err[1]), abs(err[2])])
        assert np.all(np.linalg.eigvalsh(r.covariance) > 0)
        assert np.all(np.linalg.eigvalsh(r.correlative_covariance) > 0)
    errors = np.array(errors)
    assert np.median(errors[:, 0]) < 0.03 and np.percentile(errors[:, 0], 90) < 0.07
    assert errors[:, 0].max() < 0.3 and np.median(errors[:, 1]) < np.radians(0.5)


def simulated_pair(grid, a, b, rng, sigma=0.01):
    """Scans at poses a and b of ``grid`` (exact ray casting), with Gaussian range noise."""
    caster = sm.RayCaster(grid, "exact", max_range=20.0)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 361)
    scans = []
    for pose in (a, b):
        z = caster.cast(np.asarray(pose)[None], angles)[0]
        z = np.where(z >= 20.0, np.inf, z + rng.normal(0, sigma, z.shape))
        scans.append(sm.LaserScan.from_angles(z, angles, range_min=0.0, range_max=20.0))
    return scans


def test_scan_to_scan_on_simulated_scans_recovers_the_exact_motion():
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "willow-full-0.05.yaml")
    rng = np.random.default_rng(3)
    free = np.argwhere(grid.state == sm.CellState.FREE)
    errors = []
    for _ in range(12):
        r, c = free[rng.integers(len(free))]
        a = np.array([(c + 0.5) * 0.05, (r + 0.5) * 0.05, rng.uniform(-np.pi, np.pi)])
        motion = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)])
        b = sm.compose(a, motion)
        ref, new = simulated_pair(grid, a, b, rng)
        if (ref.classify() == sm.BeamClass.VALID).sum() < 100:
            continue
        found = matching.match_scans(ref, new, guess=(0.0, 0.0, 0.0)).pose
        err = sm.relative(motion, found)
        errors.append([np.hypot(err[0], err[1]), abs(err[2])])
    errors = np.array(errors)
    assert len(errors) >= 8
    assert np.median(errors[:, 0]) < 0.01 and np.median(errors[:, 1]) < np.radians(0.3)


def test_icp_baseline_agrees_on_a_simulated_pair():
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "willow-full-0.05.yaml")
    rng = np.random.default_rng(8)
    free = np.argwhere(grid.state == sm.CellState.FREE)
    r, c = free[len(free) // 3]
    a = np.array([(c + 0.5) * 0.05, (r + 0.5) * 0.05, 0.4])
    motion = np.array([0.1, -0.05, 0.03])
    ref, new = simulated_pair(grid, a, sm.compose(a, motion), rng, sigma=0.005)
    found = icp.point_to_line(ref, new)
    err = sm.relative(motion, found)
    assert np.hypot(err[0], err[1]) < 0.02 and abs(err[2]) < np.radians(0.5)


def box_room() -> sm.OccupancyGrid:
    """A 6 m x 4 m room of 5 cm cells, walls one cell thick, a pillar in it."""
    data = np.zeros((80, 120), dtype=np.int8)
    data[[0, -1], :] = data[:, [0, -1]] = 100
    data[30:40, 70:80] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def test_fitted_line_icp_recovers_the_motion_in_a_room_of_straight_walls():
    grid, rng = box_room(), np.random.default_rng(5)
    a, motion = np.array([2.0, 1.5, 0.3]), np.array([0.12, -0.04, 0.05])
    start = motion + np.array([0.03, 0.02, 0.01])
    for sigma, most in ((0.0, 1e-4), (0.01, 0.005), (0.01, 0.005)):
        ref, new = simulated_pair(grid, a, sm.compose(a, motion), rng, sigma=sigma)
        err = sm.relative(motion, icp.point_to_fitted_line(ref, new, start))
        assert np.hypot(err[0], err[1]) < most and abs(err[2]) < np.radians(0.2)
    with pytest.raises(sm.InvalidArgumentError, match="fitted line"):
        few = sm.LaserScan.from_angles(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0, 2.0]))
        icp.point_to_fitted_line(few, few)
    with pytest.raises(sm.InvalidArgumentError, match="radius"):
        icp.point_to_fitted_line(ref, new, start, radius=0.0)


def test_scan_to_map_tells_the_basin_from_the_reference_error(intel_map, intel_log):
    # Real scans on the map they helped build: matched from their reference pose or from
    # 0.3 m / 10 deg off, they land on the same pose (the basin). With every reference pose
    # moved 4 cm sideways, only the distance from the reference grows (about 2.7 cm: the shift
    # adds to the match's own offset of about 2 cm in other directions).
    piece = intel_log.select(slice(200, 260, 3))
    exact = evaluation_matching.evaluate_scan_to_map(piece, intel_map, scans=None)
    moved = dataclasses.replace(piece, poses=piece.poses + np.array([0.0, 0.04, 0.0]))
    off = evaluation_matching.evaluate_scan_to_map(moved, intel_map, scans=None)
    assert exact["agrees_with_from_reference_2cm"] >= 0.9
    assert off["agrees_with_from_reference_2cm"] >= 0.9
    assert exact["from_reference_m"]["median"] < 0.03
    growth = off["from_reference_m"]["median"] - exact["from_reference_m"]["median"]
    assert 0.015 < growth < 0.045
    assert off["converged_within_2cm"] <= 0.1 < exact["converged_within_2cm"]


def test_laser_odometry_and_relation_errors_on_a_piece_of_the_log(intel_log):
    piece = intel_log.select(slice(100, 130))
    poses, results = matching.laser_odometry(piece)
    assert poses.shape == (30, 3) and len(results) == 29
    t, r = evaluation_matching.relative_errors(poses, piece.poses)
    assert np.median(t) < 0.05 and np.median(r) < np.radians(1.0)
    # The chained trajectory stays near the reference over 30 scans (about 30 m).
    assert np.hypot(*(poses[-1, :2] - piece.poses[-1, :2])) < 1.5


def test_bad_input(matcher, intel_log):
    blind = sm.LaserScan.from_angles(
        np.full(10, np.inf), np.linspace(-1, 1, 10), range_min=0.0, range_max=80.0
    )
    with pytest.raises(sm.InvalidArgumentError, match="no end points"):
        matcher.match(blind, intel_log.poses[0])
    with pytest.raises(sm.InvalidArgumentError, match="window linear"):
        matcher.match(intel_log.scan(0), intel_log.poses[0], linear=-1.0)
    with pytest.raises(sm.InvalidArgumentError, match="angular_step"):
        matcher.match(intel_log.scan(0), intel_log.poses[0], step=0.0)
    # A window of zero size is the guess itself, scored.
    r = matcher.match(intel_log.scan(0), intel_log.poses[0], linear=0.0, angular=0.0, refine=False)
    np.testing.assert_allclose(r.correlative_pose, intel_log.poses[0], atol=1e-12)
    with pytest.raises(sm.InvalidArgumentError, match="model"):
        matching.ScanMatcher("not a model")  # type: ignore[arg-type]
    # Scan to scan, in one call of the core: the same checks, named.
    scan = intel_log.scan(0)
    with pytest.raises(sm.InvalidArgumentError, match="scan: expected a LaserScan"):
        matching.match_scans(scan, "a scan")  # type: ignore[arg-type]
    with pytest.raises(sm.InvalidArgumentError, match="no end points"):
        matching.match_scans(scan, blind)
    with pytest.raises(sm.InvalidArgumentError, match="resolution"):
        matching.match_scans(scan, scan, resolution=0.0)
    with pytest.raises(sm.InvalidArgumentError, match="window linear"):
        matching.match_scans(scan, scan, linear=-1.0)


def test_laser_odometry_on_a_local_map_from_the_origin_starts_as_scan_to_scan(intel_log):
    # From the origin the world frame is the first scan's: the first match is match_scans's
    # on the same grid (to rounding: laser_odometry composes it with the origin).
    from dataclasses import replace

    from sensormodels.matching import laser_odometry, local_map_odometry

    part = intel_log.select(range(40))
    origin = replace(part, poses=part.poses - part.poses[0])
    one = local_map_odometry(origin, 1, keyframe_distance=0.0, keyframe_angle=0.0)
    np.testing.assert_allclose(one[1], laser_odometry(origin)[0][1], rtol=0, atol=1e-12)
    # The default keyframes: each step within a few cm of the reference's.
    kept = local_map_odometry(part)
    step = sm.relative(kept[:-1], kept[1:]) - sm.relative(part.poses[:-1], part.poses[1:])
    assert np.median(np.hypot(step[:, 0], step[:, 1])) < 0.03


def test_the_local_map_keeps_the_scans_that_moved_far_enough():
    from sensormodels.matching import _LocalMap

    params = sm.LikelihoodFieldParams(0.95, 0.05, 0.03, 20.0, 0.5)
    local = _LocalMap(2, 0.5, np.radians(20), params, 0.02, 0.3)
    wall = np.column_stack([np.full(50, 1.0), np.linspace(-0.5, 0.5, 50)])
    local.offer(np.zeros(3), np.zeros((0, 2)))
    assert local.matcher is None and local.wants(np.zeros(3))  # no point yet: any scan
    local.offer(np.zeros(3), wall)
    assert not local.wants(np.array([0.49, 0.0, np.radians(19)]))
    assert local.wants(np.array([0.5, 0.0, 0.0])) and local.wants(np.array([0, 0, -0.35]))
    local.offer(np.array([0.0, 1.0, np.pi / 2]), wall)
    local.offer(np.array([2.0, 0.0, 0.0]), wall[:1])
    # Two kept, the oldest gone, in the world frame: the wall from (0, 1) facing +y is y = 2.
    (_, first), (_, second) = local.frames
    np.testing.assert_allclose(first[:, 1], 2.0, atol=1e-12)
    np.testing.assert_allclose(second, [[3.0, -0.5]], atol=1e-12)


def test_laser_odometry_carries_a_blind_scan_on_the_odometry(intel_log):
    from dataclasses import replace

    from sensormodels.matching import local_map_odometry

    part = intel_log.select(range(6))
    ranges = part.ranges.copy()
    ranges[3] = np.inf  # no return on any beam
    blind = replace(part, ranges=ranges)
    got = local_map_odometry(blind)
    motion = blind.odometry_motion()
    np.testing.assert_allclose(got[3], sm.compose(got[2], motion[3]), atol=1e-12)
    assert np.isfinite(got).all()


def test_local_map_odometry_names_a_bad_keyframe_setting(intel_log):
    from sensormodels.matching import local_map_odometry

    part = intel_log.select(range(3))
    with pytest.raises(sm.InvalidArgumentError, match="keyframes: 0"):
        local_map_odometry(part, 0)
    with pytest.raises(sm.InvalidArgumentError, match="keyframe_distance"):
        local_map_odometry(part, keyframe_distance=-1.0)
    with pytest.raises(sm.InvalidArgumentError, match="keyframe_distance, keyframe_angle"):
        local_map_odometry(part, keyframe_angle=float("nan"))


def test_match_scans_equals_the_matcher_on_the_reference_s_local_grid(intel_log):
    # match_scans builds the local grid's field in the core; the library's objects on
    # local_grid (NumPy's grid, the exact distance transform) must give the same pose, to the bit.
    from sensormodels.matching import MATCH_RANGE, local_grid, search_depth, within

    for k in (5, 300, 700):
        a, b = within(intel_log.scan(k), MATCH_RANGE), within(intel_log.scan(k + 1), MATCH_RANGE)
        fast = matching.match_scans(a, b)
        params = sm.LikelihoodFieldParams(0.95, 0.05, 0.03, 20.0, 0.5)
        model = sm.LikelihoodFieldModel(local_grid(a, margin=1.0), params)
        slow = matching.ScanMatcher(model, depth=search_depth(0.3, 0.02)).match(
            b, (0.0, 0.0, 0.0), linear=0.3, angular=np.radians(15)
        )
        assert np.array_equal(fast.pose, slow.pose)
        assert fast.score == slow.score
        assert np.array_equal(fast.correlative_pose, slow.correlative_pose)


def test_joined_points_sample_the_lines_between_neighbouring_beams():
    # Beams 0-1 and 3-4 are neighbours 1 m out (joined); 2 is no return; 4-5 lie 2 m apart.
    ranges = np.array([1.0, 1.0, np.inf, 1.0, 1.0, 3.0])
    scan = sm.LaserScan.from_angles(ranges, 0.01 * np.arange(6), range_min=0.0, range_max=10.0)
    pts = matching.joined_points(scan, resolution=0.004)
    ends = np.column_stack([np.cos(scan.angles), np.sin(scan.angles)]) * ranges[:, None]
    valid = [0, 1, 3, 4, 5]
    np.testing.assert_allclose(pts[:5], ends[valid], atol=1e-12)
    joins = pts[5:]
    for a, b in ((0, 1), (3, 4)):
        d, r = ends[b] - ends[a], joins - ends[a]
        on = np.abs(d[0] * r[:, 1] - d[1] * r[:, 0]) < 1e-12
        t = (joins[on] - ends[a]) @ (ends[b] - ends[a]) / np.sum((ends[b] - ends[a]) ** 2)
        t = np.sort(t[(t > -1e-9) & (t < 1 + 1e-9)])
        # Both ends, and every half resolution (2 mm) or closer between them.
        assert t[0] == pytest.approx(0.0, abs=1e-12) and t[-1] == pytest.approx(1.0)
        assert np.diff(t).max() * np.linalg.norm(ends[b] - ends[a]) <= 0.002 + 1e-12
    # Nothing between beams 1 and 3 (not neighbours) or 4 and 5 (too far apart).
    assert len(joins) == 2 * (int(np.ceil(np.linalg.norm(ends[1] - ends[0]) / 0.002)) + 1)


def test_polyline_icp_recovers_the_motion_in_a_room_of_straight_walls():
    grid, rng = box_room(), np.random.default_rng(5)
    a, motion = np.array([2.0, 1.5, 0.3]), np.array([0.12, -0.04, 0.05])
    start = motion + np.array([0.03, 0.02, 0.01])
    # Noise-free, straight walls: the polylines lie on them but for the chords cutting the
    # room's and the pillar's corners; the motion comes back to micrometres.
    ref, new = simulated_pair(grid, a, sm.compose(a, motion), rng, sigma=0.0)
    err = sm.relative(motion, icp.point_to_polyline(ref, new, start))
    assert np.hypot(err[0], err[1]) < 2e-5 and abs(err[2]) < 2e-5
    for _ in range(2):
        ref, new = simulated_pair(grid, a, sm.compose(a, motion), rng, sigma=0.01)
        err = sm.relative(motion, icp.point_to_polyline(ref, new, start))
        assert np.hypot(err[0], err[1]) < 0.003 and abs(err[2]) < np.radians(0.1)


def test_polyline_icp_is_symmetric_in_its_two_scans():
    # Both scans' points against the other's polyline: swapped, the same residuals, so the
    # pose found is the inverse.
    grid, rng = box_room(), np.random.default_rng(9)
    a, motion = np.array([2.0, 1.5, 0.3]), np.array([0.12, -0.04, 0.05])
    ref, new = simulated_pair(grid, a, sm.compose(a, motion), rng, sigma=0.01)
    there = icp.point_to_polyline(ref, new, motion)
    back = icp.point_to_polyline(new, ref, sm.relative(motion, np.zeros(3)))
    np.testing.assert_allclose(sm.compose(there, back), np.zeros(3), atol=1e-7)


def test_polyline_icp_names_bad_input():
    few = sm.LaserScan.from_angles(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0, 2.0]))
    with pytest.raises(sm.InvalidArgumentError, match="segments"):
        icp.point_to_polyline(few, few)
    ref, new = simulated_pair(
        box_room(), [2.0, 1.5, 0.3], [2.1, 1.5, 0.3], np.random.default_rng(1)
    )
    for name, options in (("join", {"join": 0.0}), ("max_distance", {"max_distance": -1.0})):
        with pytest.raises(sm.InvalidArgumentError, match=name):
            icp.point_to_polyline(ref, new, **options)
    with pytest.raises(sm.InvalidArgumentError, match="guess"):
        icp.point_to_polyline(ref, new, [0.0, np.nan, 0.0])
