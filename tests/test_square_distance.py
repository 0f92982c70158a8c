"""The signed distance to the occupied squares, and the refinement on it: exact answers on
hand-made grids."""

from __future__ import annotations

import numpy as np
import pytest

import sensormodels as sm
from sensormodels.matching import ScanMatcher
from sensormodels.square_distance import SquareDistance


def one_cell() -> sm.OccupancyGrid:
    """6 x 6 cells of 1 m at the origin, the cell (2, 2) occupied: the square [2, 3] x [2, 3]."""
    data = np.zeros((6, 6), dtype=np.int8)
    data[2, 2] = 100
    return sm.OccupancyGrid(data, 1.0, (0.0, 0.0, 0.0))


def test_signed_distances_to_a_square():
    field = SquareDistance(one_cell())
    points = [[4.0, 2.5], [3.5, 3.5], [2.8, 2.5], [2.5, 1.2]]
    distance, grad = field.signed(points)
    np.testing.assert_allclose(distance, [1.0, np.sqrt(0.5), -0.2, 0.8], atol=1e-12)
    np.testing.assert_allclose(grad[0], [1.0, 0.0], atol=1e-12)  # away from the face
    np.testing.assert_allclose(grad[1], [np.sqrt(0.5)] * 2, atol=1e-12)  # away from the corner
    np.testing.assert_allclose(grad[2], [1.0, 0.0], atol=1e-12)  # inside: toward the face
    np.testing.assert_allclose(grad[3], [0.0, -1.0], atol=1e-12)


def test_the_nearest_square_is_not_always_the_nearest_centres():
    # From (3.95, 1.6) both centres are about as near; the square of (4, 2) is four times nearer.
    data = np.zeros((4, 6), dtype=np.int8)
    data[0, 2] = data[2, 4] = 100  # squares [2, 3] x [0, 1] and [4, 5] x [2, 3]
    field = SquareDistance(sm.OccupancyGrid(data, 1.0, (0.0, 0.0, 0.0)))
    p = np.array([[3.95, 1.6]])
    brute = min(
        np.hypot(max(abs(p[0, 0] - cx) - 0.5, 0), max(abs(p[0, 1] - cy) - 0.5, 0))
        for cx, cy in ((2.5, 0.5), (4.5, 2.5))
    )
    assert field.signed(p)[0][0] == pytest.approx(brute, abs=1e-12)


def test_signed_distances_agree_with_brute_force_on_random_grids():
    rng = np.random.default_rng(7)
    for _ in range(20):
        data = np.where(rng.random((12, 15)) < 0.2, 100, 0).astype(np.int8)
        grid = sm.OccupancyGrid(data, 0.5, (-1.0, 2.0, 0.0))
        field = SquareDistance(grid)
        p = np.column_stack([rng.uniform(-1, 6.5, 300), rng.uniform(2, 8, 300)])
        centres = np.argwhere(data == 100)[:, ::-1] * 0.5 + [-0.75, 2.25]
        free = np.argwhere(data == 0)[:, ::-1] * 0.5 + [-0.75, 2.25]

        def nearest(points, squares):
            gap = np.maximum(np.abs(points[:, None, :] - squares[None]) - 0.25, 0.0)
            return np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)

        cell = np.floor((p - [-1.0, 2.0]) / 0.5).astype(int)
        inside = data[cell[:, 1], cell[:, 0]] == 100
        want = np.where(inside, -nearest(p, free), nearest(p, centres))
        near = np.abs(want) <= 0.5  # within one cell: exact (farther it may over-estimate)
        np.testing.assert_allclose(field.signed(p)[0][near], want[near], atol=1e-12)
        assert near.sum() > 100


def room() -> sm.OccupancyGrid:
    data = np.zeros((100, 160), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[40:46, 60:66] = 100  # a pillar, so that no direction is left unfixed
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def test_refinement_recovers_the_pose_of_an_exact_scan():
    # A noise-free scan cast exactly (to the cells' faces): the signed distances are all zero
    # at the truth, and the refinement finds it from 3 cm / 1 degree off; the likelihood
    # field's (cell centres) refinement stays about half a cell away.
    grid = room()
    caster = sm.RayCaster(grid, "exact", max_range=20.0)
    truth = np.array([2.7, 1.9, 0.35])
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    ranges = caster.cast([truth], angles)[0]
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=20.0)
    start = truth + np.array([0.03, -0.02, np.radians(1.0)])
    got = SquareDistance(grid).refine(scan, start)
    np.testing.assert_allclose(got, truth, atol=1e-6)
    field = sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.02, 20.0, 1.0))
    hector = ScanMatcher(field).match(scan, start).pose
    assert np.hypot(*(hector - truth)[:2]) > 0.005


def test_bad_input_is_named():
    with pytest.raises(sm.InvalidArgumentError, match="unknown"):
        SquareDistance(one_cell(), unknown="maybe")
    with pytest.raises(sm.InvalidArgumentError, match="blocked and free"):
        SquareDistance(sm.OccupancyGrid(np.zeros((3, 3), dtype=np.int8), 1.0))
    with pytest.raises(sm.InvalidArgumentError, match="reach"):
        SquareDistance(one_cell()).refine(
            sm.LaserScan.from_angles([1.0], [0.0], range_min=0.0, range_max=5.0), [0, 0, 0], reach=0
        )
