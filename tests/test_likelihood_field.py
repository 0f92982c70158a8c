"""The likelihood field model ([PR] Table 6.3): field values, scoring, gradient, nav2's scoring."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sensormodels as sm
from conftest import DATA
from sensormodels.evaluation.held_out import held_out_split


def hand_made():
    """30 x 20 cells of 0.1 m, origin (-1, 0.5): two occupied blocks, an unknown patch."""
    data = np.zeros((20, 30), dtype=np.int8)
    data[5:8, 10:12] = 100
    data[15, 25] = 100
    data[2:4, 2:6] = -1
    return sm.OccupancyGrid(data, 0.1, (-1.0, 0.5, 0.0))


def brute_force_field(grid, model):
    """log p per cell: the nearest occupied cell's centre by checking every one."""
    occupied = np.argwhere(grid.state == sm.CellState.OCCUPIED)
    rows, cols = np.indices(grid.state.shape)
    d = np.full(grid.state.shape, np.inf)
    for r, c in occupied:
        d = np.minimum(d, np.hypot(rows - r, cols - c) * grid.resolution)
    d = np.minimum(d, model.params.max_distance)
    s = model.params.sigma_hit
    p = model.params.z_hit * np.exp(-0.5 * (d / s) ** 2) / (s * np.sqrt(2 * np.pi))
    p += model.params.z_rand / model.params.max_range
    field = np.log(p)
    if model.unknown == "uniform":
        field[grid.state == sm.CellState.UNKNOWN] = np.log(1 / model.params.max_range)
    return field


@pytest.mark.parametrize("unknown", ["free", "uniform"])
def test_field_equals_brute_force(unknown):
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.15, 8.0, max_distance=0.6), unknown=unknown
    )
    np.testing.assert_allclose(model.field, brute_force_field(grid, model), rtol=1e-5, atol=1e-5)


def reference_scores(model, scan, poses, off_value):
    """Sum of the field at the cell of every scored end point, looked up in numpy."""
    grid = model.grid
    keep = np.isfinite(scan.ranges) & (scan.ranges < model.params.max_range)
    out = []
    for x, y, t in poses:
        ex = x + scan.ranges[keep] * np.cos(t + scan.angles[keep])
        ey = y + scan.ranges[keep] * np.sin(t + scan.angles[keep])
        i = np.floor((ex - grid.origin[0]) / grid.resolution).astype(int)
        j = np.floor((ey - grid.origin[1]) / grid.resolution).astype(int)
        on = (i >= 0) & (j >= 0) & (i < grid.width) & (j < grid.height)
        v = np.full(ex.shape, off_value)
        v[on] = model.field[j[on], i[on]]
        out.append(v.sum())
    return np.array(out)


@pytest.mark.parametrize("off_map", ["far", "uniform"])
def test_scores_equal_a_lookup_per_end_point(off_map):
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.15, 8.0, max_distance=0.6), off_map=off_map
    )
    rng = np.random.default_rng(1)
    # 37 beams: the vector kernels' remainder runs too; some end points off the map.
    angles = np.linspace(-2.5, 2.5, 37)
    ranges = rng.uniform(0.05, 2.5, 37)
    ranges[[3, 9]] = [np.inf, 8.0]  # no return, and a reading at max_range: both skipped
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=8.0)
    poses = np.column_stack(
        [rng.uniform(-1.5, 2.5, 50), rng.uniform(0.0, 3.0, 50), rng.uniform(-4, 4, 50)]
    )
    off = np.log(1 / 8.0) if off_map == "uniform" else model.field.min()
    got, counts = model.log_likelihood(scan, poses), model.counts(scan)
    np.testing.assert_allclose(got, reference_scores(model, scan, poses, off), rtol=1e-5)
    assert counts == {"invalid": 0, "max_range": 2, "max_beams": 0, "scored": 35}


def test_gradient_equals_finite_differences():
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.15, 8.0, max_distance=0.6)
    )
    angles = np.linspace(-1.0, 1.0, 25)
    scan = sm.LaserScan.from_angles(np.full(25, 1.1), angles, range_min=0.0, range_max=8.0)
    mount = (0.05, 0.02, 0.1)
    pose = np.array([0.23, 1.07, 0.4])
    value, grad = model.value_and_gradient(scan, pose, mount)
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        plus = model.value_and_gradient(scan, pose + d, mount)[0]
        minus = model.value_and_gradient(scan, pose - d, mount)[0]
        assert grad[k] == pytest.approx((plus - minus) / (2 * h), rel=1e-4, abs=1e-4)
    # The bilinear value agrees with the nearest-cell score to within the field's variation.
    nearest = model.log_likelihood(scan, pose[None], sensor_pose=mount)[0]
    assert abs(value - nearest) < 25 * np.ptp(model.field) / 2


@settings(max_examples=25, deadline=None)
@given(x=st.floats(-1.0, 2.0), y=st.floats(0.5, 2.5), t=st.floats(-3.2, 3.2), r=st.floats(0.1, 2.0))
def test_bilinear_value_is_continuous_in_the_pose(x, y, t, r):
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.15, 8.0, max_distance=0.6)
    )
    scan = sm.LaserScan.from_angles([r, r], [0.0, 1.0], range_min=0.0, range_max=8.0)
    a = model.value_and_gradient(scan, [x, y, t])[0]
    b = model.value_and_gradient(scan, [x + 1e-7, y - 1e-7, t + 1e-7])[0]
    assert abs(a - b) < 1e-3


def test_nav2_weights_follow_nav2_amcl():
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.6, 0.4, 0.2, 8.0, max_distance=0.6)
    )
    angles = np.linspace(-1.5, 1.5, 11)
    ranges = np.linspace(0.4, 2.4, 11)
    ranges[4] = np.inf
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=8.0)
    pose = np.array([0.3, 1.2, 0.2])
    got = model.nav2_weights(scan, pose[None], max_beams=6)[0]
    # step = (11 - 1) // (6 - 1) = 2: beams 0, 2, 4 (no return, skipped), 6, 8, 10.
    p = 1.0
    for k in (0, 2, 6, 8, 10):
        hx = pose[0] + ranges[k] * np.cos(pose[2] + angles[k])
        hy = pose[1] + ranges[k] * np.sin(pose[2] + angles[k])
        i = int(np.floor((hx - grid.origin[0]) / grid.resolution + 0.5))
        j = int(np.floor((hy - grid.origin[1]) / grid.resolution + 0.5))
        on = 0 <= i < grid.width and 0 <= j < grid.height
        z = float(model.distance[j, i]) if on else 0.6
        pz = 0.6 * np.exp(-(z * z) / (2 * 0.2**2)) + 0.4 / 8.0
        p += pz**3
    assert got == pytest.approx(p, rel=1e-12)
    # No pose, no weight (it was finite: an off-map pose's).
    both = model.nav2_weights(scan, np.array([pose, [np.nan, 1.2, 0.2]]), max_beams=6)
    assert both[0] == pytest.approx(p) and np.isnan(both[1])
    with pytest.raises(sm.InvalidArgumentError, match="max_beams"):
        model.nav2_weights(scan, pose[None], max_beams=2.5)


def test_bad_input_and_degenerate_scans():
    grid = hand_made()
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.15, 8.0, max_distance=0.6)
    )
    # All max-range: no end points, every pose scores 0 (log of an empty product).
    rays = np.linspace(0, 1, 5)
    blind = sm.LaserScan.from_angles(np.full(5, np.inf), rays, range_min=0.0, range_max=8.0)
    got, counts = model.log_likelihood(blind, [[0.0, 1.0, 0.0]] * 2), model.counts(blind)
    np.testing.assert_array_equal(got, [0.0, 0.0])
    assert counts["scored"] == 0 and counts["max_range"] == 5
    empty = sm.LaserScan.from_angles(np.zeros(0), np.zeros(0), range_min=0.0, range_max=8.0)
    assert model.log_likelihood(empty, [[0.0, 1.0, 0.0]])[0] == 0.0
    # A pose far off the map: every end point scores the off-map value.
    one = sm.LaserScan.from_angles([1.0, 1.5], [0.0, 0.5], range_min=0.0, range_max=8.0)
    far = model.log_likelihood(one, [[1e6, -1e6, 0.0], [np.nan, 0.0, 0.0]])
    assert far[0] == pytest.approx(2 * model.field.min(), rel=1e-6) and np.isnan(far[1])
    with pytest.raises(sm.InvalidArgumentError, match="z_hit \\+ z_rand"):
        sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.7, 0.7, 0.15, 8.0))
    with pytest.raises(sm.InvalidArgumentError, match="sigma_hit: 0"):
        sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.0, 8.0))
    with pytest.raises(sm.InvalidArgumentError, match="unknown: 'maybe'"):
        sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.7, 0.3, 0.1, 8.0), unknown="maybe")
    assert (
        sm.LikelihoodFieldModel(
            grid, sm.LikelihoodFieldParams(7, 3, 0.1, 8.0, normalize=True)
        ).params.z_hit
        == 0.7
    )


def test_real_map_field_is_highest_on_walls():
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "willow-full-0.05.yaml")
    model = sm.LikelihoodFieldModel(grid, sm.LikelihoodFieldParams(0.9, 0.1, 0.1, 30.0))
    occupied = grid.state == sm.CellState.OCCUPIED
    assert np.all(model.field[occupied] == model.field.max())
    assert np.all(model.distance[occupied] == 0)


def test_fit_recovers_the_mixture_of_distances():
    rng = np.random.default_rng(0)
    n = 200_000
    d = np.where(rng.uniform(size=n) < 0.8, np.abs(rng.normal(0, 0.07, n)), rng.uniform(0, 2, n))
    result = sm.LikelihoodFieldParams.fit(d, max_range=8.0, max_distance=2.0)
    assert result.converged
    assert result.params.z_hit == pytest.approx(0.8, abs=0.01)
    assert result.params.sigma_hit == pytest.approx(0.07, rel=0.02)
    assert np.all(np.diff(result.log_likelihood_trace) >= -1e-12)
    assert isinstance(result.params, sm.LikelihoodFieldParams) and result.params.max_range == 8.0
    with pytest.raises(sm.InvalidArgumentError, match="d: distances must be >= 0"):
        sm.LikelihoodFieldParams.fit([-1.0], max_range=8.0)


def test_fit_on_the_embedded_log_against_a_held_out_map(intel_log):
    from sensormodels import learning
    from sensormodels.mapping import build_map

    map_scans, fit_scans, _ = held_out_split(len(intel_log))
    grid = build_map(intel_log.select(map_scans), 0.05).grid
    d = learning.end_point_distances(intel_log, grid, fit_scans)
    no_return = np.isinf(intel_log.ranges[fit_scans]).sum()
    assert d.size == len(fit_scans) * intel_log.beams - no_return
    model = sm.LikelihoodFieldModel(
        grid, sm.LikelihoodFieldParams.fit(d, intel_log.range_max).params
    )
    # Most end points land within a cell or two of the map's walls.
    assert model.params.z_hit > 0.8 and 0.01 < model.params.sigma_hit < 0.1


def test_a_mass_at_zero_distance_meets_the_sigma_floor():
    """End points placed on the walls by a map matcher: 90 % of the distances exactly 0 (in an
    occupied cell), the rest spread over the 2 m cap. The unbounded EM drives sigma to nothing;
    the floor holds it at half a cell and says so."""
    rng = np.random.default_rng(3)
    d = np.concatenate([np.zeros(5400), rng.uniform(0, 2, 600)])
    free = sm.LikelihoodFieldParams.fit(d, 30.0)
    assert free.params.sigma_hit < 1e-3
    floored = sm.LikelihoodFieldParams.fit(d, 30.0, min_sigma=0.025)
    assert floored.params.sigma_hit == pytest.approx(0.025)
    assert floored.at_bounds == ("sigma_hit",)
    spread = sm.LikelihoodFieldParams.fit(np.abs(rng.normal(0, 0.05, 6000)), 30.0, min_sigma=0.025)
    assert spread.at_bounds == () and spread.params.sigma_hit == pytest.approx(0.05, rel=0.1)
