"""Scan features ([PR] 6.6): lines, corners and doors exact on synthetic rooms, the lines'
covariance against Monte Carlo, real lines on the map's walls, bad input, the command."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA
from sensormodels.cli import main
from sensormodels.features import CORNER, DOOR, FeatureParams, extract_features


def _cast(angles: np.ndarray, walls: list[tuple[float, float, float, float]]) -> np.ndarray:
    """Ranges from the origin to the nearest wall segment along each bearing."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    w = np.array(walls)
    ex, ey = (w[:, 2] - w[:, 0])[None], (w[:, 3] - w[:, 1])[None]
    det = -c * ey + s * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-w[None, :, 0] * ey + w[None, :, 1] * ex) / det
        u = (c * w[None, :, 1] - s * w[None, :, 0]) / det
    t = np.where((t > 1e-9) & (u >= -1e-12) & (u <= 1 + 1e-12), t, np.inf)
    return t.min(axis=1)


ROOM = [
    (-5, -1.5, 3, -1.5),
    (3, -1.5, 3, 2),
    (-5, 2, -5, -1.5),
    (3, 2, 1.4, 2),
    (0.5, 2, -5, 2),
    (3, 4, -5, 4),
]


def _scan(walls, noise=0.0, rng=None, beams=1081):
    angles = np.linspace(-0.75 * np.pi, 0.75 * np.pi, beams)
    r = _cast(angles, walls)
    if noise:
        r = r + rng.normal(0, noise, r.shape)
    return sm.LaserScan(r, angles[0], angles[1] - angles[0], 0.0, 30.0)


def test_a_room_with_a_door_gives_its_walls_corners_and_door():
    f = extract_features(_scan(ROOM))
    walls = {(1.5, -np.pi / 2), (3.0, 0.0), (2.0, np.pi / 2)}
    found = {(round(r, 9), round(a, 9)) for r, a in f.lines[:, :2]}
    assert {(round(r, 9), round(a, 9)) for r, a in walls} <= found
    assert f.corners[:, :2] == pytest.approx(np.array([[3, -1.5], [3, 2]]), abs=1e-9)
    assert len(f.doors) == 1
    assert f.doors[0, :3] == pytest.approx([0.95, 2.0, 0.9], abs=0.05)
    lm = f.landmarks()
    assert list(lm[:, 2]) == [CORNER, CORNER, DOOR]
    assert lm[0, :2] == pytest.approx([np.hypot(3, 1.5), np.arctan2(-1.5, 3)], abs=1e-9)


def test_the_line_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    wall = [(3.0, -2.0, 3.0, 2.0)]
    fits = np.array([extract_features(_scan(wall, 0.01, rng, 361)).lines[0] for _ in range(400)])
    assert fits[:, 0].mean() == pytest.approx(3.0, abs=1e-3)
    predicted = np.sqrt(np.median(fits[:, [2, 3]], axis=0))
    assert np.std(fits[:, [0, 1]], axis=0) == pytest.approx(predicted, rel=0.15)


def test_scans_with_too_few_points_have_no_features_and_bad_parameters_are_named():
    empty = sm.LaserScan(np.full(10, np.inf), -0.5, 0.1, 0.0, 30.0)
    f = extract_features(empty)
    assert f.points == 0 and f.counts() == {"lines": 0, "corners": 0, "doors": 0}
    one = sm.LaserScan(np.r_[1.0, np.full(9, np.nan)], -0.5, 0.1, 0.0, 30.0)
    assert extract_features(one).points == 1
    with pytest.raises(sm.InvalidArgumentError, match="split_distance"):
        extract_features(_scan(ROOM), FeatureParams(split_distance=-1.0))
    with pytest.raises(sm.InvalidArgumentError, match="door_width"):
        extract_features(_scan(ROOM), FeatureParams(door_width=(1.2, 0.7)))
    with pytest.raises(sm.InvalidArgumentError, match="min_points"):
        extract_features(_scan(ROOM), FeatureParams(min_points=2))


def test_real_lines_lie_on_the_maps_walls(intel_log):
    grid = sm.build_map(intel_log, resolution=0.05).grid
    dist = sm.distance_transform(grid)
    offsets = []
    for i in range(0, len(intel_log), 30):
        f = extract_features(intel_log.scan(i))
        pose = sm.compose(intel_log.poses[i], intel_log.sensor_pose)
        for row in f.lines:
            t = np.linspace(0, 1, 11)[:, None]
            pts = row[[5, 6]] * (1 - t) + row[[7, 8]] * t
            c, s = np.cos(pose[2]), np.sin(pose[2])
            world = pose[:2] + pts @ np.array([[c, s], [-s, c]])
            offsets.extend(_lookup(grid, dist, world))
    assert len(offsets) > 1000
    assert np.median(offsets) < 0.06


def _lookup(grid, dist, world):
    """The distance transform's values at world points on the map."""
    col = ((world[:, 0] - grid.origin[0]) / grid.resolution).astype(int)
    row = ((world[:, 1] - grid.origin[1]) / grid.resolution).astype(int)
    ok = (row >= 0) & (row < dist.shape[0]) & (col >= 0) & (col < dist.shape[1])
    return list(np.asarray(dist)[row[ok], col[ok]])


def test_the_command_prints_each_scans_features(capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["features", log, "--scan", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scans"] == 1 and out["per_scan"][0]["lines"] == out["lines"] > 0
    assert set(out["per_scan"][0]["features"]) == {"lines", "corners", "doors"}
    assert main(["features", log, "--scan", "99999"]) == 2
