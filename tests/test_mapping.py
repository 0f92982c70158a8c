"""Occupancy grid mapping with known poses, against a brute-force reference and on real data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import sensormodels as sm
from sensormodels import _core
from sensormodels.scan import ScanLog


def brute_force_cells(start, angle, length, resolution, origin, step=1e-4):
    """Cells a segment passes through, found by dense sampling (misses only corner clips)."""
    t = np.arange(0.0, length, step)
    xy = np.asarray(start) + t[:, None] * [np.cos(angle), np.sin(angle)]
    cells = np.floor((xy - origin) / resolution).astype(int)
    keep = np.ones(len(cells), dtype=bool)
    keep[1:] = np.any(cells[1:] != cells[:-1], axis=1)
    return [tuple(c) for c in cells[keep]]


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(0.6, 5.4),
    y=st.floats(0.6, 5.4),
    angle=st.floats(-np.pi, np.pi),
    z=st.floats(0.05, 3.0),
)
def test_one_beam_updates_match_brute_force(x, y, angle, z):
    resolution, origin = 0.5, np.array([-3.0, -3.0])  # holds every end point
    size = 24
    log_odds = np.zeros((size, size), dtype=np.float32)
    _core.accumulate_scans(
        log_odds,
        resolution,
        list(origin),
        np.array([[z]]),
        np.array([angle]),
        np.array([[x, y, 0.0]]),
        [0.0, 0.0, 0.0],
        [1.0, -0.5, 0.0, 10.0, 5.0],
    )
    cells = brute_force_cells((x, y), angle, z, resolution, origin)
    end_grid = (
        np.array([x, y]) + z * np.array([np.cos(angle), np.sin(angle)]) - origin
    ) / resolution
    # Which side of a boundary an end point exactly on it falls is a matter of rounding (1e-16).
    assume(np.all(np.abs(end_grid - np.round(end_grid)) > 1e-9))
    end = tuple(np.floor(end_grid).astype(int))
    free = {c for c in cells if c != end}
    got_free = {(i, j) for j, i in zip(*np.nonzero(log_odds < 0), strict=True)}
    got_hit = {(i, j) for j, i in zip(*np.nonzero(log_odds > 0), strict=True)}
    assert got_hit == {end}
    # Sampling can miss a cell the segment only clips at a corner; every sampled cell is found.
    assert free <= got_free
    for i, j in got_free - free:
        assert _segment_clips_cell((x, y), angle, z, i, j, resolution, origin)


def _segment_clips_cell(start, angle, length, i, j, resolution, origin):
    lo = origin + resolution * np.array([i, j])
    hi = lo + resolution
    d = np.array([np.cos(angle), np.sin(angle)])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - start) / d, (hi - start) / d
    t_in = np.nanmax(np.minimum(t1, t2))
    t_out = np.nanmin(np.maximum(t1, t2))
    return t_in <= t_out + 1e-9 and t_in <= length + 1e-9 and t_out >= -1e-9


def box_log(resolution=0.1):
    """A robot in the middle of a 4 m x 4 m box, one 360-beam scan with exact wall ranges."""
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    pose = np.array([2.0, 2.0, 0.3])
    heading = pose[2] + angles
    with np.errstate(divide="ignore"):
        tx = np.where(np.cos(heading) > 0, 2.0, 2.0) / np.abs(np.cos(heading))
        ty = 2.0 / np.abs(np.sin(heading))
    ranges = np.minimum(tx, ty) - 1e-6
    ranges[::45] = np.inf  # some no-returns
    ranges[1] = np.nan  # and an invalid reading
    return ScanLog(
        ranges=ranges[None, :],
        angle_min=-np.pi,
        angle_increment=2 * np.pi / 360,
        range_min=0.0,
        range_max=10.0,
        stamps=np.zeros(1),
        poses=pose[None, :],
    )


def test_box_walls_are_occupied_and_inside_is_free():
    log = box_log()
    result = sm.build_map(log, 0.1, clear_range=1.0)
    grid = result.grid
    assert result.skipped == 1 and result.cleared == 8 and result.hits == 351
    assert result.off_grid_updates == 0
    ends = sm.end_points(log.ranges[0], log.angles, log.poses[0])[0]
    ends = ends[np.isfinite(ends).all(axis=1)]
    cells = grid.world_to_cell(ends)
    # Grazing beams cross some wall cells before their own end point and clear them a little.
    assert (grid.state[cells[:, 1], cells[:, 0]] == sm.CellState.OCCUPIED).mean() > 0.9
    centre = grid.world_to_cell([[2.0, 2.0], [1.5, 2.5]])
    assert (grid.state[centre[:, 1], centre[:, 0]] == sm.CellState.FREE).all()
    # Nothing beyond the walls was observed.
    outside = grid.world_to_cell([[4.05, 2.0], [2.0, -0.05]])
    assert (grid.state[outside[:, 1], outside[:, 0]] == sm.CellState.UNKNOWN).all()


def test_intel_map_explains_its_own_scans(intel_log):
    result = sm.build_map(intel_log, 0.05)
    grid = result.grid
    assert result.skipped == 0 and result.hits + result.cleared == intel_log.ranges.size
    ends = sm.end_points(intel_log.ranges, intel_log.angles, intel_log.poses, intel_log.sensor_pose)
    ends = ends.reshape(-1, 2)
    ends = ends[np.isfinite(ends).all(axis=1)]
    cells = grid.world_to_cell(ends)
    occupied = grid.state[cells[:, 1], cells[:, 0]] == sm.CellState.OCCUPIED
    # Most end points land in occupied cells (at 5 cm, a few cm of pose error and grazing
    # beams move the rest next to them); the trajectory runs through free space.
    assert occupied.mean() > 0.6
    track = grid.world_to_cell(intel_log.poses[:, :2])
    assert (grid.state[track[:, 1], track[:, 0]] == sm.CellState.FREE).mean() > 0.95


def test_bad_mapping_arguments(intel_log):
    with pytest.raises(sm.InvalidArgumentError, match="resolution: -0.05"):
        sm.build_map(intel_log, -0.05)
    with pytest.raises(sm.InvalidArgumentError, match="p_occupied, p_free"):
        sm.build_map(intel_log, 0.05, p_occupied=0.4)
    with pytest.raises(sm.ShapeError, match="poses: 2 poses for 910 scans"):
        sm.build_map(intel_log, 0.05, poses=np.zeros((2, 3)))
    bad = intel_log.poses.copy()
    bad[5, 2] = np.nan
    with pytest.raises(sm.InvalidArgumentError, match=r"poses: value nan at index \(5, 2\)"):
        sm.build_map(intel_log, 0.05, poses=bad)
