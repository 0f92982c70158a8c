"""The Cramér-Rao bound of a pose from one scan: exact answers on a hand-made room, and a Monte
Carlo of an efficient estimator approaching it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

import sensormodels as sm
from sensormodels.cramer_rao import (
    WallRuns,
    pose_bound,
    range_gradients,
    range_information,
    relative_bound,
    seen_from,
    unknown_walls_bound,
)
from sensormodels.geometry import relative

SIGMA = 0.02


def room() -> sm.OccupancyGrid:
    """8 m x 5 m inside walls one 0.05 m cell thick, origin (0, 0): walls at x = 0.05 and
    7.95, y = 0.05 and 4.95 (their inner faces)."""
    data = np.zeros((100, 160), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def pillar_room() -> sm.OccupancyGrid:
    """The room with a 1 m x 0.5 m pillar, x 5.0-6.0, y 3.0-3.5."""
    data = np.asarray(room().data).copy()
    data[60:70, 100:120] = 100
    return sm.OccupancyGrid(data, 0.05, (0.0, 0.0, 0.0))


def gaussian(max_range: float = 20.0) -> sm.BeamParams:
    return sm.BeamParams(1.0, 0.0, 0.0, 0.0, sigma_hit=SIGMA, lambda_short=1.0, max_range=max_range)


def test_a_gaussian_reading_carries_one_over_sigma_squared():
    assert range_information(gaussian(), [0.5, 3.0, 12.0]) == pytest.approx(1 / SIGMA**2, rel=1e-6)
    # Outliers dilute it; a beam expecting no return carries nothing.
    mixed = sm.BeamParams(0.8, 0.05, 0.05, 0.1, sigma_hit=SIGMA, lambda_short=1.0, max_range=20.0)
    diluted = range_information(mixed, [3.0])[0]
    assert 0.5 / SIGMA**2 < diluted < 0.85 / SIGMA**2
    assert (range_information(gaussian(), [20.0, 25.0]) == 0.0).all()


def test_four_perpendicular_beams_fix_x_and_y_but_not_the_heading():
    # Beams along the axes meet the walls head on: each range moves one for one with x or y
    # (two beams an axis: variance sigma^2 / 2) and not at all with the heading.
    caster = sm.RayCaster(room(), "exact", max_range=20.0)
    angles = [0.0, np.pi / 2, np.pi, -np.pi / 2]
    bound = pose_bound(caster, gaussian(), [3.0, 2.0, 0.0], angles)
    assert bound[0, 0] == pytest.approx(SIGMA**2 / 2, rel=1e-6)
    assert bound[1, 1] == pytest.approx(SIGMA**2 / 2, rel=1e-6)
    assert bound[2, 2] == np.inf


def test_a_beam_at_an_angle_to_its_wall_sees_the_heading():
    # One wall at distance d, beam at bearing a from its normal: z = d / cos(a), and
    # dz / dtheta = z tan(a); with beams on both sides the heading is fixed.
    caster = sm.RayCaster(room(), "exact", max_range=20.0)
    x, a = 3.0, 0.3
    bound = pose_bound(caster, gaussian(), [x, 2.0, 0.0], [a, -a, np.pi + a, np.pi - a])
    left, right = x - 0.05, 7.95 - x
    dz = [right * np.tan(a) / np.cos(a), left * np.tan(a) / np.cos(a)]
    information = 2 * sum(d**2 for d in dz) / SIGMA**2  # heading only: x-y terms cancel
    assert np.isfinite(bound[2, 2])
    assert bound[2, 2] >= 1 / information * (1 - 1e-6)  # the heading shares what x and y hold


def test_an_efficient_estimator_approaches_the_bound():
    # Least squares is the maximum-likelihood estimator under Gaussian noise, and efficient at
    # small noise: its covariance over many scans approaches the bound.
    caster = sm.RayCaster(room(), "exact", max_range=20.0)
    truth = np.array([2.7, 1.9, 0.35])
    angles = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    bound = pose_bound(caster, gaussian(), truth, angles)
    expected = caster.cast([truth], angles)[0]
    rng = np.random.default_rng(5)
    estimates = []
    for _ in range(300):
        z = expected + rng.normal(0.0, SIGMA, len(angles))
        fit = least_squares(
            lambda p, z=z: caster.cast([p], angles)[0] - z, truth, diff_step=1e-6, xtol=1e-12
        )
        estimates.append(fit.x)
    sample = np.cov(np.array(estimates).T)
    np.testing.assert_allclose(np.diag(sample), np.diag(bound), rtol=0.25)
    # No estimator beats it: the sample's variances are not below the bound beyond sampling.
    assert (np.diag(sample) > 0.75 * np.diag(bound)).all()


def test_only_exact_casters_are_differentiated():
    with pytest.raises(sm.InvalidArgumentError, match="exact"):
        pose_bound(sm.RayCaster(room(), "lut", max_range=20.0), gaussian(), [3, 2, 0], [0.0])


def box_ranges(walls: np.ndarray, origin: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """Ranges from robot pose ``origin`` (in a frame) along ``bearings`` to the inside of a box
    ``walls`` = (turn, x0, x1, y0, y1): the box's axes turned by ``turn`` in that frame."""
    turn = walls[0]
    c, s = np.cos(turn), np.sin(turn)
    px, py = c * origin[0] + s * origin[1], -s * origin[0] + c * origin[1]
    heading = origin[2] + bearings - turn
    dx, dy = np.cos(heading), np.sin(heading)
    along_x = np.where(dx > 0, (walls[2] - px) / dx, (walls[1] - px) / dx)
    along_y = np.where(dy > 0, (walls[4] - py) / dy, (walls[3] - py) / dy)
    return np.minimum(along_x, along_y)


def joint_least_squares_covariance(model, start: np.ndarray, za, zb, seed: int) -> np.ndarray:
    """The sample covariance of b's pose over 300 noisy pairs of scans (za, zb plus Gaussian
    noise), each estimated by joint least squares over v = (b's pose in a's frame, the walls)
    from ``start``: the maximum-likelihood estimator when ``model(v)`` gives both scans'
    ranges."""
    rng = np.random.default_rng(seed)
    estimates = []
    for _ in range(300):
        a = za + rng.normal(0.0, SIGMA, len(za))
        b = zb + rng.normal(0.0, SIGMA, len(zb))
        z = np.concatenate([a, b])
        estimates.append(least_squares(lambda v, z=z: model(v) - z, start, xtol=1e-12).x[:3])
    return np.cov(np.array(estimates).T)


def test_scan_to_scan_the_bound_is_what_an_estimator_of_the_walls_too_reaches():
    # Two scans in the room, the walls unknown to the estimator: joint least squares over the
    # pose of b in a's frame and the box (its turn and four walls in a's frame) is the
    # maximum-likelihood estimator; its covariance over many pairs approaches the bound.
    caster = sm.RayCaster(room(), "exact", max_range=20.0)
    pose_a, pose_b = np.array([2.7, 1.9, 0.35]), np.array([3.4, 2.3, 0.6])
    angles = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    bound = relative_bound(caster, gaussian(), pose_a, pose_b, angles)
    truth = relative(pose_a, pose_b)
    # The box in a's frame: turned by -theta_a, its walls the room's (0.05, 7.95, 0.05, 4.95)
    # less a's position.
    x, y = pose_a[:2]
    box = np.array([-pose_a[2], 0.05 - x, 7.95 - x, 0.05 - y, 4.95 - y])
    za = caster.cast([pose_a], angles)[0]
    zb = caster.cast([pose_b], angles)[0]
    start = np.concatenate([truth, box])
    np.testing.assert_allclose(box_ranges(box, np.zeros(3), angles), za, atol=1e-9)
    np.testing.assert_allclose(box_ranges(box, truth, angles), zb, atol=1e-9)

    def ranges(v: np.ndarray) -> np.ndarray:
        walls = v[3:]
        return np.concatenate(
            [box_ranges(walls, np.zeros(3), angles), box_ranges(walls, v[:3], angles)]
        )

    sample = joint_least_squares_covariance(ranges, start, za, zb, seed=7)
    np.testing.assert_allclose(np.diag(sample), np.diag(bound), rtol=0.25)
    # Each scan's own bound alone is well below: both scans' noise counts.
    own = pose_bound(caster, gaussian(), pose_b, angles)
    assert (np.diag(bound) > 1.5 * np.diag(own)).all()


def test_a_surface_one_scan_cannot_see_does_not_count_for_the_other():
    caster = sm.RayCaster(pillar_room(), "exact", max_range=20.0)
    below, above = [5.5, 1.0, np.pi / 2], [5.5, 4.5, -np.pi / 2]
    # Eight beams round (bearing 0 is the fifth, pi / 2 the seventh). From below: straight
    # ahead to the pillar's underside, to the left to the wall at x = 0.05.
    angles = np.linspace(-np.pi, np.pi, 8, endpoint=False)
    assert seen_from(caster, below, above, angles)[[4, 6]].tolist() == [False, True]
    # The other way round: its beam ahead ends on the pillar's top, which below cannot see.
    assert not seen_from(caster, above, below, angles)[4]
    # A laser sees only its own bearings' span: beams down to the floor wall are seen from a
    # laser facing the same way, not from one turned round (its span then looks up).
    down = np.linspace(-0.3, -np.pi + 0.3, 5)
    seen = seen_from(caster, [1.0, 1.0, 0.0], [3.0, 1.0, 0.0], down)
    # ... but for the last, on the wall at x = 0.05, 3.04 rad round from the second: off its span.
    assert seen.tolist() == [True, True, True, True, False]
    assert not seen_from(caster, [1.0, 1.0, 0.0], [3.0, 1.0, np.pi], down).any()


def test_a_beam_passing_a_walls_end_takes_the_slope_of_its_own_piece():
    caster = sm.RayCaster(pillar_room(), "exact", max_range=20.0)
    # Straight up, 5 micrometres left of the pillar: the beam passes it to the wall at y = 4.95;
    # a step of 1e-5 m right puts it on the pillar's underside (2 m nearer). Its own piece, the
    # far wall, does not move with x; a central difference would say -1e5.
    z, g = range_gradients(caster, [5.0 - 5e-6, 1.0, np.pi / 2], [0.0], (0.0, 0.0, 0.0))
    assert z[0] == pytest.approx(3.95)
    assert g[0, 0] == pytest.approx(0.0, abs=1e-6)
    assert g[0, 1] == pytest.approx(-1.0, abs=1e-6)  # the far wall comes 1 m nearer a metre up


def staircase() -> sm.OccupancyGrid:
    """A 10 x 10 grid of 0.1 m cells: a wall along the bottom row, and three steps going up
    from (5, 1): cells (5, 1), (6, 1), (6, 2), (7, 2), (7, 3)."""
    data = np.zeros((10, 10), dtype=np.int8)
    data[0, :] = 100
    for i, j in ((5, 1), (6, 1), (6, 2), (7, 2), (7, 3)):
        data[j, i] = 100
    return sm.OccupancyGrid(data, 0.1, (0.0, 0.0, 0.0))


def test_wall_runs_are_the_straight_runs_of_cell_faces():
    runs = WallRuns(sm.RayCaster(staircase(), "exact", max_range=5.0))
    up = runs.labels["y+"]  # faces with the blocked cell below, free above: on line j
    # The floor's top face runs from x = 0 to 0.5 (cells 0-4), broken by the first step.
    assert len({up[1, i] for i in range(5)}) == 1 and up[1, 4] > 0
    assert up[1, 5] == -1  # above row 0 at column 5 is the step's cell: no face
    assert up[2, 5] > 0 and up[2, 5] != up[2, 6] + 1000  # the first step's top, one cell
    assert up[2, 6] == -1 and up[3, 6] > 0 and up[3, 6] != up[2, 5]
    # Middles along the line, in cells: the floor's top 0-5 (its own run), a step 5-6.
    assert runs.middles[up[1, 0]] == pytest.approx(2.5)
    assert runs.middles[up[2, 5]] == pytest.approx(5.5)
    # Off the map is free: the floor's bottom face is a run of all 10 cells.
    assert runs.middles[runs.labels["y-"][0, 0]] == pytest.approx(5.0)


def test_a_beam_is_keyed_to_the_run_it_ends_on_with_its_slopes():
    caster = sm.RayCaster(staircase(), "exact", max_range=5.0)
    runs = WallRuns(caster)
    # Straight down from (0.4, 0.45) onto the floor's top (y = 0.1), and at 45 degrees
    # down-left, both on the floor's top: at x = 0.4 and 0.05.
    run, g, h, info = runs.beams(gaussian(5.0), np.array([0.4, 0.45, 0.0]),
                                 [-np.pi / 2, -3 * np.pi / 4], (0.0, 0.0, 0.0))  # fmt: skip
    assert run.tolist() == [runs.labels["y+"][1, 0]] * 2
    # The range grows by 1 / |u_y| per metre the face moves down: the offset is the face's y,
    # and the beams go down (u_y < 0), so dz / dy_face = 1 / u_y.
    np.testing.assert_allclose(h[:, 0], [-1.0, -np.sqrt(2)], rtol=1e-9)
    # A turn about the run's middle (x = 0.25) moves the face at the hit by its arm.
    np.testing.assert_allclose(h[:, 1], h[:, 0] * np.array([0.15, -0.20]), atol=1e-9)
    np.testing.assert_allclose(info, 1 / SIGMA**2, rtol=1e-3)
    np.testing.assert_allclose(g[0], [0.0, 1.0, 0.0], atol=1e-6)


def line_ranges(lines: np.ndarray, origin: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """Ranges from ``origin`` along ``bearings`` to the nearest of ``lines`` (rows: the normal's
    angle and the distance from the frame's origin, n . p = d) in front: a convex room."""
    normals = np.column_stack([np.cos(lines[:, 0]), np.sin(lines[:, 0])])
    heading = origin[2] + bearings
    u = np.column_stack([np.cos(heading), np.sin(heading)])
    along = (lines[:, 1] - normals @ origin[:2])[None, :] / (u @ normals.T)
    return np.where(along > 0, along, np.inf).min(axis=1)


def test_scan_to_scan_with_each_wall_unknown_an_estimator_of_the_walls_reaches_the_bound():
    # The room's four walls each a line of its own (offset and turn) unknown to the estimator:
    # joint least squares over b's pose in a's frame and the four lines, the maximum-likelihood
    # estimator, reaches unknown_walls_bound.
    caster = sm.RayCaster(room(), "exact", max_range=20.0)
    pose_a, pose_b = np.array([2.7, 1.9, 0.35]), np.array([3.4, 2.3, 0.6])
    angles = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    bound = unknown_walls_bound(caster, gaussian(), pose_a, pose_b, angles)
    truth = relative(pose_a, pose_b)
    # The walls in a's frame: normals pointing out of the room, n . p = d.
    c, s = np.cos(pose_a[2]), np.sin(pose_a[2])
    inner = np.array([[np.pi, -0.05], [0.0, 7.95], [-np.pi / 2, -0.05], [np.pi / 2, 4.95]])
    normals = np.column_stack([np.cos(inner[:, 0]), np.sin(inner[:, 0])])
    lines = np.column_stack([inner[:, 0] - pose_a[2], inner[:, 1] - normals @ pose_a[:2]])
    za, zb = (caster.cast([p], angles)[0] for p in (pose_a, pose_b))
    np.testing.assert_allclose(line_ranges(lines, np.zeros(3), angles), za, atol=1e-9)
    np.testing.assert_allclose(line_ranges(lines, truth, angles), zb, atol=1e-9)
    assert c and s  # the frame is turned: the walls are not along its axes

    def ranges(v: np.ndarray) -> np.ndarray:
        walls = v[3:].reshape(4, 2)
        return np.concatenate(
            [line_ranges(walls, np.zeros(3), angles), line_ranges(walls, v[:3], angles)]
        )

    v0 = np.concatenate([truth, lines.ravel()])
    sample = joint_least_squares_covariance(ranges, v0, za, zb, seed=11)
    np.testing.assert_allclose(np.diag(sample), np.diag(bound), rtol=0.25)
    # And it is the bound of that model computed by brute force: the information of both
    # scans' ranges over (b's pose, the four lines) by central differences, the lines
    # eliminated.
    step = 1e-7
    jac = np.column_stack(
        [(ranges(v0 + step * e) - ranges(v0 - step * e)) / (2 * step) for e in np.eye(11)]
    )
    full = np.linalg.inv(jac.T @ jac / SIGMA**2)
    np.testing.assert_allclose(bound, full[:3, :3], rtol=1e-4, atol=1e-12)


def test_a_staircase_step_seen_by_a_beam_of_each_scan_adds_nothing():
    # Two scans of the staircase's floor and of its first step's top: against the known map
    # the step's beam adds to what the floor's say; with the walls unknown, a one-cell run seen
    # by one beam of each scan fixes its own line and nothing of the pose.
    caster = sm.RayCaster(staircase(), "exact", max_range=5.0)
    pose_a, pose_b = np.array([0.3, 0.6, 0.0]), np.array([0.32, 0.61, 0.01])
    down = np.array([-np.pi / 2 - 0.3, -np.pi / 2, -np.pi / 2 + 0.3, np.arctan2(-0.4, 0.25)])
    for pose in (pose_a, pose_b):
        heading = pose[2] + down[3]
        ends = caster.cast([pose], down)[0]
        assert ends[3] * np.sin(heading) + pose[1] == pytest.approx(0.2)  # the step's top
        assert 0.5 < ends[3] * np.cos(heading) + pose[0] < 0.6
    runs = WallRuns(caster)
    floor_only = unknown_walls_bound(caster, gaussian(5.0), pose_a, pose_b, down[:3], runs=runs)
    with_step = unknown_walls_bound(caster, gaussian(5.0), pose_a, pose_b, down, runs=runs)
    assert np.isfinite(floor_only[1, 1])
    np.testing.assert_allclose(with_step[1:, 1:], floor_only[1:, 1:], rtol=1e-6)
    known_floor = pose_bound(caster, gaussian(5.0), pose_b, down[:3])
    known_step = pose_bound(caster, gaussian(5.0), pose_b, down)
    assert known_step[1, 1] < 0.9 * known_floor[1, 1]
