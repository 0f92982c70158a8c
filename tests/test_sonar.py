"""Sonar: time of flight, the cone against a dense fan of exact rays, the cone table, specular
echoes, firing schedules and crosstalk, the sonar beam model's fit, and bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sensormodels as sm
from sensormodels.sonar import firing_schedule, reading_duration


def room() -> sm.OccupancyGrid:
    """6 m x 5 m of 5 cm cells: walls, a pillar, a slanted wall and a table."""
    data = np.zeros((100, 120), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[40:46, 50:56] = 100
    for k in range(30):
        data[60 + k, 80 + k] = 100
    data[20:24, 90:110] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def free_poses(grid, n, rng, margin=0.0):
    """Poses in free cells at least ``margin`` metres from every obstacle."""
    free = np.argwhere((grid.state == sm.CellState.FREE) & (sm.distance_transform(grid) >= margin))
    pick = free[rng.integers(0, len(free), n)]
    xy = (pick[:, ::-1] + rng.uniform(0, 1, (n, 2))) * grid.resolution
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])


# --- time of flight ----------------------------------------------------------------------------


def test_range_is_half_the_path_and_the_inverse_undoes_it():
    t = np.array([0.0, 0.001, 0.0606])
    np.testing.assert_allclose(sm.time_of_flight_range(t, 330.0), 330.0 * t / 2)
    np.testing.assert_allclose(sm.time_of_flight(sm.time_of_flight_range(t, 330.0), 330.0), t)
    light = sm.time_of_flight_range(2 * 10.0 / 299_792_458.0 * 1.000293, "light")
    assert light == pytest.approx(10.0, rel=1e-12)


def test_the_lectures_ring_takes_0_06_s_a_reading_and_1_45_s_a_scan():
    assert reading_duration(10.0, 330.0) == pytest.approx(2 * 10 / 330)
    assert round(reading_duration(10.0, 330.0), 2) == 0.06
    grid = room()
    sim = sm.RingSimulator(grid, sm.SonarRing.uniform(24, max_range=10.0), speed=330.0)
    assert sim.scan_time("sequential") == pytest.approx(24 * 2 * 10 / 330)
    assert round(sim.scan_time("sequential"), 2) == 1.45
    assert sim.scan_time("groups:4") == pytest.approx(6 * 2 * 10 / 330)


def test_speed_of_sound_against_published_values():
    # Dry air: 331.3 m/s at 0 C and 343.2 m/s at 20 C (ideal gas, gamma 1.4, M 28.96 g/mol).
    assert sm.speed_of_sound(0.0) == pytest.approx(331.3, abs=0.05)
    assert sm.speed_of_sound(20.0) == pytest.approx(343.2, abs=0.05)
    # Humidity lightens the air: saturated air at 20 C is 1-1.5 m/s faster.
    gain = sm.speed_of_sound(20.0, 1.0) - sm.speed_of_sound(20.0, 0.0)
    assert 1.0 < gain < 1.5


def test_bad_times_and_conditions_are_named():
    with pytest.raises(sm.InvalidArgumentError, match="t: -0.1"):
        sm.time_of_flight_range([0.1, -0.1], 330.0)
    with pytest.raises(sm.InvalidArgumentError, match="d:"):
        sm.time_of_flight([-1.0])
    with pytest.raises(sm.InvalidArgumentError, match="relative_humidity"):
        sm.speed_of_sound(20.0, 1.5)
    with pytest.raises(sm.InvalidArgumentError, match="medium"):
        sm.time_of_flight_range([0.1], "water")


# --- the cone ---------------------------------------------------------------------------------


def dense_fan(grid, poses, opening, max_range, rays=2001):
    """The reference: the nearest hit of a dense fan of exact rays across the cone."""
    caster = sm.RayCaster(grid, "exact", max_range=max_range)
    offsets = np.linspace(-opening / 2, opening / 2, rays)
    return caster.cast(poses, offsets).min(axis=1)


@pytest.mark.parametrize("opening_deg", [5.0, 15.0, 30.0])
def test_the_cone_is_the_limit_of_a_dense_fan_of_exact_rays(opening_deg):
    grid = room()
    poses = free_poses(grid, 400, np.random.default_rng(1))
    opening = np.radians(opening_deg)
    cone = sm.SonarCone(grid, opening, 5.0)
    got = cone.cast(poses, [[0.0, 0.0, 0.0]])[:, 0]
    fan = dense_fan(grid, poses, opening, 5.0)
    # Every fan ray's hit is a blocked point of the sector, so the exact cone is never farther;
    # the fan misses the true nearest point by at most the gap between its rays.
    assert np.all(got <= fan + 1e-9)
    gap = fan * (opening / 2000)
    assert np.all(fan - got <= gap + 1e-9)
    assert np.median(fan - got) < 1e-4


def test_the_cone_table_is_near_the_exact_cone():
    grid = room()
    poses = free_poses(grid, 2000, np.random.default_rng(2))
    opening = np.radians(15)
    exact = sm.SonarCone(grid, opening, 5.0).cast(poses, [[0, 0, 0]])[:, 0]
    table = sm.SonarCone(grid, opening, 5.0, theta_bins=240).cast(poses, [[0, 0, 0]])[:, 0]
    error = np.abs(table - exact)
    # The origin moves by up to 0.71 cell (3.5 cm) and the axis by up to 0.75 deg.
    assert np.median(error) < 0.02
    assert np.mean(error < 0.1) > 0.95


def test_specular_walls_are_heard_only_within_the_critical_angle():
    grid = room()
    cone = sm.SonarCone(grid, np.radians(15), 5.0, critical_angle=np.radians(30))
    plain = sm.SonarCone(grid, np.radians(15), 5.0)
    # 1 m from the left wall (x = 0.05), facing it head on and at 45 deg.
    head_on = np.array([[1.05, 2.5, np.pi]])
    oblique = np.array([[1.05, 2.5, np.pi - np.radians(45)]])
    assert cone.cast(head_on, [[0, 0, 0]])[0, 0] == pytest.approx(1.0, abs=1e-9)
    assert cone.cast(oblique, [[0, 0, 0]])[0, 0] == 5.0  # no surface in the cone echoes
    edge = 1.0 / np.cos(np.radians(45 - 7.5))
    assert plain.cast(oblique, [[0, 0, 0]])[0, 0] == pytest.approx(edge, abs=1e-9)


def test_echo_points_lie_on_the_walls_at_the_cones_range():
    grid = room()
    cone = sm.SonarCone(grid, np.radians(15), 5.0)
    rays = free_poses(grid, 300, np.random.default_rng(4))
    echo = cone.echo(rays)
    hit = np.isfinite(echo[:, 1])
    assert hit.mean() > 0.9
    dist = np.hypot(echo[hit, 1] - rays[hit, 0], echo[hit, 2] - rays[hit, 1])
    np.testing.assert_allclose(dist, echo[hit, 0], atol=1e-9)
    np.testing.assert_allclose(echo[:, 0], cone.cast(rays, [[0, 0, 0]])[:, 0] * 1)


# --- the ring simulator -----------------------------------------------------------------------


def test_crosstalk_is_zero_when_sequential_and_grows_with_the_group_size():
    grid = room()
    ring = sm.SonarRing.uniform(24, max_range=5.0)
    mixture = sm.BeamParams(0.85, 0.05, 0.05, 0.05, 0.03, 0.5, 5.0)
    sim = sm.RingSimulator(grid, ring, mixture, critical_angle=np.radians(30))
    poses = free_poses(grid, 400, np.random.default_rng(3))
    rates = [
        sim.simulate(poses, schedule, rng=7).crosstalk_fraction
        for schedule in ("sequential", "groups:2", "groups:4", "groups:8", "groups:24")
    ]
    assert rates[0] == 0.0
    assert all(b >= a for a, b in itertools.pairwise(rates))
    assert rates[-1] > rates[1] + 0.05


def test_readings_are_stamped_while_the_robot_moves():
    grid = room()
    ring = sm.SonarRing.uniform(8, max_range=5.0)
    sim = sm.RingSimulator(grid, ring, speed=343.0)
    stamps = np.array([0.0, 2.0])
    path = np.array([[1.0, 2.5, 0.0], [3.0, 2.5, 0.0]])
    out = sim.simulate(path, "sequential", rng=0, stamps=stamps)
    period = sim.scan_time()
    assert out.ranges.shape == (int(2.0 // period), 8)
    fire = np.arange(out.ranges.size).reshape(out.ranges.shape) * sim.slot_time
    np.testing.assert_allclose(out.poses[..., 0], 1.0 + fire, atol=1e-12)  # 1 m/s along x
    np.testing.assert_allclose(out.stamps, fire + 2 * out.ranges / 343.0)


def test_the_sonar_beam_model_fit_recovers_the_mixture_the_simulator_drew():
    grid = room()
    # 10 m of range in a 6 m x 5 m room: every cone meets a wall, so every reading is drawn
    # from the mixture (a cone that meets nothing reads max range, the time-out).
    ring = sm.SonarRing.uniform(24, max_range=10.0)
    mixture = sm.BeamParams(0.7, 0.15, 0.05, 0.1, 0.04, 1.0, 10.0)
    sim = sm.RingSimulator(grid, ring, mixture)
    poses = free_poses(grid, 3000, np.random.default_rng(5), margin=0.3)  # the ring off the walls
    scans = sim.simulate(poses, "sequential", rng=6).scans()
    fit = sm.SonarBeamParams.fit(scans, poses, grid, opening=ring.opening)
    got = fit.params.mixture
    for name in ("z_hit", "z_short", "z_rand", "sigma_hit"):
        assert getattr(got, name) == pytest.approx(getattr(mixture, name), rel=0.05), name
    assert got.lambda_short == pytest.approx(1.0, rel=0.15)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize("opening", [0.0, -0.1, 2 * np.pi, 7.0, np.nan])
def test_bad_openings_are_named(opening):
    grid = room()
    with pytest.raises(sm.InvalidArgumentError, match="opening"):
        sm.SonarCone(grid, opening, 5.0)
    with pytest.raises(sm.InvalidArgumentError, match="opening"):
        sm.SonarRing.uniform(8, opening=opening)


@pytest.mark.parametrize("bins", [0, -3, 2.5, "12", np.nan])
def test_a_cone_table_needs_a_whole_count_of_headings(bins):
    # 2.5 was truncated to 2 bins; a count is refused unless it is whole (12.0 is 12).
    with pytest.raises(sm.InvalidArgumentError, match="theta_bins"):
        sm.SonarCone(room(), 0.5, 5.0, theta_bins=bins)
    assert sm.SonarCone(room(), 0.5, 5.0, theta_bins=12.0).theta_bins == 12


def test_bad_rings_and_schedules_are_named():
    with pytest.raises(sm.InvalidArgumentError, match="mounts"):
        sm.SonarRing(np.zeros((0, 3)))
    with pytest.raises(sm.InvalidArgumentError, match="n: 0"):
        sm.SonarRing.uniform(0)
    with pytest.raises(sm.InvalidArgumentError, match="fires twice"):
        firing_schedule([[0, 1], [1, 2]], 3)
    with pytest.raises(sm.InvalidArgumentError, match="never fire"):
        firing_schedule([[0], [2]], 3)
    with pytest.raises(sm.InvalidArgumentError, match="schedule"):
        firing_schedule("groups:0", 3)
    with pytest.raises(sm.InvalidArgumentError, match="critical_angle"):
        sm.SonarCone(room(), 0.3, 5.0, critical_angle=2.0)
    ring = sm.SonarRing.uniform(4)
    with pytest.raises(sm.ShapeError, match="ranges"):
        sm.SonarScan(np.ones(3), ring)


@settings(max_examples=60, deadline=None)
@given(
    cells=st.lists(st.tuples(st.integers(0, 19), st.integers(0, 19)), min_size=1, max_size=40),
    # On the map: a transducer off it (y = 1.0 is past the top row) reads max range, as
    # documented, while a ray from there may still enter the map.
    x=st.floats(0.0, 1.0, exclude_max=True),
    y=st.floats(0.0, 1.0, exclude_max=True),
    theta=st.floats(-np.pi, np.pi),
    opening=st.floats(0.01, 6.2),
)
def test_the_cone_lies_between_the_nearest_obstacle_and_any_ray_of_its_fan(
    cells, x, y, theta, opening
):
    data = np.zeros((20, 20), dtype=np.int8)
    for i, j in cells:
        data[j, i] = 100
    grid = sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))
    pose = np.array([[x, y, theta]])
    got = sm.SonarCone(grid, opening, 2.0).cast(pose, [[0.0, 0.0, 0.0]])[0, 0]
    if got == 0.0:
        return  # the transducer stands in an obstacle
    # Below: the distance to the nearest obstacle anywhere (point to square, brute force).
    blocked = np.argwhere(data == 100)[:, ::-1] * 0.05
    dx = np.maximum(np.maximum(blocked[:, 0] - x, 0.0), x - (blocked[:, 0] + 0.05))
    dy = np.maximum(np.maximum(blocked[:, 1] - y, 0.0), y - (blocked[:, 1] + 0.05))
    assert got >= min(np.hypot(dx, dy).min(), 2.0) - 1e-9
    # Above: every ray of the fan hits a blocked point of the sector, or nothing within 2 m.
    assert got <= dense_fan(grid, pose, opening, 2.0, rays=501)[0] + 1e-9
