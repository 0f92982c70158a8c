"""Ray casting and the distance transform: exact answers on hand-made grids, every method
against ``exact`` on the real maps, the distance transform against brute force and scipy."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

import sensormodels as sm
from conftest import DATA
from sensormodels.raycast import METHODS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _poses import free_poses, uniform_poses

APPROXIMATE = ("bresenham", "cddt", "pcddt", "lut")


def box_grid() -> sm.OccupancyGrid:
    """10 x 10 cells of 1 m, origin (-3, 2): an occupied ring, free inside, two diagonal
    obstacles (4, 5) and (5, 4) touching at the corner (5, 5), an unknown cell at (7, 2)."""
    data = np.zeros((10, 10), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[5, 4] = data[4, 5] = 100  # data[row, col]: cells (4, 5) and (5, 4)
    data[2, 7] = -1
    return sm.OccupancyGrid(data, 1.0, (-3.0, 2.0, 0.0))


def world(i: float, j: float) -> tuple[float, float]:
    """World position of grid point (i, j) of the box grid."""
    return (-3.0 + i, 2.0 + j)


def cast(method, grid, x, y, theta, **kw):
    return float(
        sm.RayCaster(grid, method, max_range=kw.pop("max_range", 30.0), **kw).cast_rays(
            [[x, y, theta]]
        )[0]
    )


@pytest.mark.parametrize(
    ("start", "theta", "want"),
    [
        ((1.5, 3.5), 0.0, 7.5),  # along +x to the ring at x = 9
        ((1.5, 2.5), 0.0, 5.5),  # along +x: the unknown cell (7, 2) stops it at x = 7
        ((8.5, 2.5), np.pi, 0.5),  # along -x: the same cell, from the other side, at x = 8
        ((1.5, 1.5), np.pi / 2, 7.5),  # along +y to the ring at y = 9
        ((1.5, 8.5), -np.pi / 2, 7.5),  # along -y to the ring at y = 1
        ((5.5, 5.5), np.pi / 4, 3.5 * np.sqrt(2)),  # diagonal, through cell corners, to (9, 9)
        ((5.5, 5.5), -3 * np.pi / 4, 0.5 * np.sqrt(2)),  # diagonal into the corner of (4, 5)
        ((0.5, 5.5), 0.0, 0.0),  # starts inside the ring
    ],
)
def test_exact_answers_on_axes_and_diagonals(start, theta, want):
    x, y = world(*start)
    assert cast("exact", box_grid(), x, y, theta) == pytest.approx(want, abs=1e-12)


def test_ray_through_the_corner_between_two_occupied_cells():
    # From (3.5, 3.5) at 45 deg the ray passes exactly through (5, 5), where cells (4, 5) and
    # (5, 4) touch: it does not leak between them and stops at the corner.
    x, y = world(3.5, 3.5)
    for method in ("exact", "marching"):
        assert cast(method, box_grid(), x, y, np.pi / 4) == pytest.approx(
            1.5 * np.sqrt(2), abs=1e-12
        )


def test_unknown_policy():
    x, y = world(8.5, 2.5)
    assert cast("exact", box_grid(), x, y, np.pi, unknown="occupied") == pytest.approx(0.5)
    assert cast("exact", box_grid(), x, y, np.pi, unknown="free") == pytest.approx(7.5)


def open_grid() -> sm.OccupancyGrid:
    """8 x 6 free cells of 0.5 m with origin (1, -2): nothing to hit."""
    return sm.OccupancyGrid(np.zeros((6, 8), dtype=np.int8), 0.5, (1.0, -2.0, 0.0))


def test_off_map_policies_and_max_range():
    grid = open_grid()  # spans x in [1, 5], y in [-2, 1]
    # A ray that never hits returns max_range, or the border with off_map="hit".
    assert cast("exact", grid, 2.0, 0.0, 0.0, max_range=10.0) == 10.0
    assert cast("exact", grid, 2.0, 0.0, 0.0, max_range=10.0, off_map="hit") == pytest.approx(3.0)
    assert cast("exact", grid, 2.0, 0.0, 0.0, max_range=2.0, off_map="hit") == pytest.approx(2.0)
    # Starting off the map: 0 inside the "wall", or entering the map and crossing it.
    assert cast("exact", grid, 0.0, 0.0, 0.0, off_map="hit") == 0.0
    assert cast("exact", grid, 0.0, 0.0, 0.0, max_range=7.0) == 7.0
    box = box_grid()  # enters the ring's column 0 at x = -3 from x = -5: range 2
    assert cast("exact", box, -5.0, 7.5, 0.0) == pytest.approx(2.0)
    assert cast("exact", box, -5.0, 7.5, np.pi) == 30.0


@pytest.mark.parametrize("method", METHODS)
def test_every_compass_direction_in_an_open_map(method):
    grid = open_grid()
    x0, y0 = 2.6, -0.7
    thetas = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    rays = np.column_stack([np.full(16, x0), np.full(16, y0), thetas])
    got = sm.RayCaster(grid, method, max_range=10.0, off_map="hit").cast_rays(rays)
    # Distance to the border rectangle [1, 5] x [-2, 1], by the slab formula.
    c, s = np.cos(thetas), np.sin(thetas)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (5 - x0) / c, np.where(c < 0, (1 - x0) / c, np.inf))
        ty = np.where(s > 0, (1 - y0) / s, np.where(s < 0, (-2 - y0) / s, np.inf))
    want = np.minimum(tx, ty)
    # bresenham measures between (shifted) cell centres, cddt / lut snap the heading: 2.5 cells.
    tol = 1e-9 if method in ("exact", "marching") else 2.5 * grid.resolution
    np.testing.assert_allclose(got, want, atol=tol)


@pytest.mark.parametrize("method", METHODS)
def test_nan_poses_give_nan_and_bad_arguments_are_named(method):
    rc = sm.RayCaster(box_grid(), method, max_range=5.0)
    out = rc.cast([[np.nan, 5.0, 0.0], [0.0, 5.0, 0.0]], [0.0, 0.1])
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()
    with pytest.raises(sm.ShapeError, match="angles: expected a 1-D array"):
        rc.cast([[0.0, 5.0, 0.0]], [[0.0]])
    with pytest.raises(sm.ShapeError, match=r"rays: expected shape \(N, 3\)"):
        rc.cast_rays([[0.0, 1.0]])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_range": 0.0}, "max_range: 0.0"),
        ({"max_range": -1.0}, "max_range: -1.0"),
        ({"method": "magic"}, "method: 'magic'"),
        ({"unknown": "maybe"}, "unknown: 'maybe'"),
        ({"off_map": "wrap"}, "off_map: 'wrap'"),
        ({"theta_bins": 0, "method": "cddt"}, "theta_bins: 0"),
    ],
)
def test_bad_caster_arguments(kwargs, match):
    with pytest.raises(sm.InvalidArgumentError, match=match):
        sm.RayCaster(box_grid(), **kwargs)


def test_empty_grid_is_refused():
    with pytest.raises(sm.ShapeError, match="non-empty"):
        sm.OccupancyGrid(np.zeros((0, 3), dtype=np.int8), 0.1)


def test_cast_composes_the_mounting_pose():
    grid = box_grid()
    x, y = world(2.0, 3.5)
    rc = sm.RayCaster(grid, "exact")
    # Robot at (2, 3.5) facing -x, the laser 0.5 m ahead of it (at 1.5) and turned around: +x.
    got = rc.cast([[x, y, np.pi]], [0.0, np.pi / 2], sensor_pose=[0.5, 0.0, np.pi])
    np.testing.assert_allclose(got[0], [7.5, 5.5])  # ahead to x = 9; to its left, up to y = 9


# --- real maps ---------------------------------------------------------------------------------
REAL = ["basement_hallways_5cm", "willow-full-0.05", "synthetic.map"]
#: Documented accuracy against exact, rays from random free points of the real maps, max range
#: 200 cells: (share within one cell, mean error in cells) that every map meets. Measured
#: (benchmarks/raycast.py prints it): bresenham 0.57-0.96 / 0.2-4.1, cddt 0.72-0.97 / 0.2-3.6,
#: lut (120 headings) 0.74-0.96 / 0.3-3.4; willow-full is the hardest (long diagonal corridors).
TOLERANCE = {"bresenham": (0.5, 5.0), "cddt": (0.65, 4.5), "pcddt": (0.65, 4.5), "lut": (0.65, 4.5)}


@pytest.fixture(scope="module", params=REAL)
def real_grid(request):
    return sm.OccupancyGrid.from_yaml(DATA / "maps" / f"{request.param}.yaml")


def free_rays(grid, n, seed):
    return free_poses(grid, n, np.random.default_rng(seed))


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_methods_agree_with_exact_on_real_maps(real_grid, seed):
    rays = free_rays(real_grid, 20_000, seed)
    max_range = 200 * real_grid.resolution
    exact = sm.RayCaster(real_grid, "exact", max_range=max_range).cast_rays(rays)
    marching = sm.RayCaster(real_grid, "marching", max_range=max_range).cast_rays(rays)
    np.testing.assert_allclose(marching, exact, atol=1e-9)
    for method, (share, mean_cells) in TOLERANCE.items():
        got = sm.RayCaster(real_grid, method, max_range=max_range).cast_rays(rays)
        err = np.abs(got - exact) / real_grid.resolution
        assert np.mean(err <= 1.0) >= share, method
        assert err.mean() <= mean_cells, method


@pytest.mark.parametrize(("unknown", "off_map"), [("occupied", "max_range"), ("free", "hit")])
def test_lut_entries_are_exact_ranges_from_cell_centres(real_grid, unknown, off_map):
    # 15 bins: no heading passes exactly through cell corners from a centre, where the world ->
    # grid rounding of a cast from world coordinates may legitimately pick the other corner cell.
    # 25 m: the build's walks jump through open space and leave the map (unknown cells free).
    kw = {"max_range": 25.0, "unknown": unknown, "off_map": off_map}
    rc = sm.RayCaster(real_grid, "lut", theta_bins=15, **kw)
    exact = sm.RayCaster(real_grid, "exact", **kw)
    open_cells = real_grid.state == sm.CellState.FREE
    if unknown == "free":
        open_cells |= real_grid.state == sm.CellState.UNKNOWN
    cells = np.argwhere(open_cells)[::211]
    x0, y0, _ = real_grid.origin
    for b in range(15):
        rays = np.column_stack(
            [
                x0 + (cells[:, 1] + 0.5) * real_grid.resolution,
                y0 + (cells[:, 0] + 0.5) * real_grid.resolution,
                np.full(len(cells), b * 2 * np.pi / 15),
            ]
        )
        np.testing.assert_allclose(rc.cast_rays(rays), exact.cast_rays(rays), atol=0.0005)


def test_each_caster_agrees_with_exact_under_either_unknown_policy():
    # The peers' work (unknown free, rays from anywhere on the map) and AMCL's (unknown blocks,
    # rays from free cells) on a map with 1.2 M unknown cells: under each policy every caster
    # meets its documented accuracy against exact under the same policy. Measured (20,000 rays,
    # 200 cells): within one cell 0.84-0.89 (free) and 0.94-0.96 (occupied, free-cell rays
    # 0.70-0.78), mean error 1.4-1.8 / 0.3-0.5 cells.
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "basement_hallways_5cm.yaml")
    whole = uniform_poses(grid, 20_000, np.random.default_rng(3))
    max_range = 200 * grid.resolution
    answers = {}
    for unknown, rays in (("free", whole), ("occupied", free_rays(grid, 20_000, 3))):
        exact = sm.RayCaster(grid, "exact", max_range=max_range, unknown=unknown).cast_rays(rays)
        answers[unknown] = exact
        for method in METHODS:
            got = sm.RayCaster(grid, method, max_range=max_range, unknown=unknown).cast_rays(rays)
            err = np.abs(got - exact) / grid.resolution
            if method in ("exact", "marching"):
                assert err.max() <= 1e-9, (method, unknown)
            else:
                share, mean_cells = TOLERANCE[method]
                assert np.mean(err <= 1.0) >= share, (method, unknown)
                assert err.mean() <= mean_cells, (method, unknown)
    # The policies differ where it matters: rays from free cells that meet unknown space.
    free_policy = sm.RayCaster(grid, "exact", max_range=max_range, unknown="free")
    differ = free_policy.cast_rays(free_rays(grid, 20_000, 3)) != answers["occupied"]
    assert differ.mean() > 0.05


def test_lut_save_load_and_memory_limit(tmp_path):
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "lse_arena.yaml")
    rc = sm.RayCaster(grid, "lut", max_range=5.0, theta_bins=36)
    path = rc.save(tmp_path / "arena.npz")
    back = sm.RayCaster.load(path, grid)
    rays = free_rays(grid, 2000, 1)
    np.testing.assert_array_equal(back.cast_rays(rays), rc.cast_rays(rays))
    need = sm.lut_memory(grid, theta_bins=36, max_range=5.0)
    with pytest.raises(sm.InvalidArgumentError, match=r"memory_limit: the lookup table would need"):
        sm.RayCaster(grid, "lut", max_range=5.0, theta_bins=36, memory_limit=need - 1)
    assert sm.RayCaster(grid, "lut", max_range=5.0, theta_bins=36, memory_limit=need).nbytes > 0
    other = sm.OccupancyGrid.from_yaml(DATA / "maps" / "turtlebot3_world.yaml")
    with pytest.raises(sm.FileFormatError, match="saved for a"):
        sm.RayCaster.load(path, other)
    with pytest.raises(sm.InvalidArgumentError, match="has no table to save"):
        sm.RayCaster(grid, "exact").save(tmp_path / "x.npz")


def test_memory_is_estimated_before_it_is_taken():
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "lse_arena.yaml")
    # A cddt with a huge bin count had no guard at all.
    with pytest.raises(sm.InvalidArgumentError, match="memory_limit: the transform would need"):
        sm.RayCaster(grid, "cddt", max_range=5.0, theta_bins=10**7)
    # A lut's build walked max_range / resolution cells a heading: 1,000 km on this map.
    near, far = (sm.lut_memory(grid, theta_bins=8, max_range=r) for r in (5.0, 1e6))
    assert far < 3 * near  # the walks stop at the map's size
    assert sm.RayCaster(grid, "lut", max_range=1e6, theta_bins=8).nbytes < 3 * near
    # and what they give stays exact's (1 km: a quantum of 1.5 cm), from cell centres.
    far_lut = sm.RayCaster(grid, "lut", max_range=1e3, theta_bins=8)
    free = np.argwhere(grid.state == sm.CellState.FREE)[::97]
    x0, y0, _ = grid.origin
    centres = (np.fliplr(free) + 0.5) * grid.resolution + [x0, y0]
    rays = np.column_stack([centres, np.full(len(free), 3 * 2 * np.pi / 8)])
    exact = sm.RayCaster(grid, "exact", max_range=1e3).cast_rays(rays)
    np.testing.assert_allclose(far_lut.cast_rays(rays), exact, atol=0.008)
    # A cast's output is estimated before it is allocated (1e7 poses x 180 beams: 14.4 GB).
    small = sm.RayCaster(grid, "exact", max_range=5.0, memory_limit=100_000)
    with pytest.raises(sm.InvalidArgumentError, match=r"poses: 100 x 180 ranges would take"):
        small.cast(np.zeros((100, 3)), np.zeros(180))
    assert small.cast(np.zeros((10, 3)), np.zeros(180)).shape == (10, 180)


# --- distance transform ------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 12), st.integers(1, 12)),
    density=st.floats(0.0, 0.6),
    seed=st.integers(0, 2**32 - 1),
)
def test_distance_transform_equals_brute_force(shape, density, seed):
    rng = np.random.default_rng(seed)
    occupied = rng.uniform(size=shape) < density
    data = np.where(occupied, 100, 0).astype(np.int8)
    grid = sm.OccupancyGrid(data, 0.25)
    got = sm.distance_transform(grid)
    obstacles = np.argwhere(occupied)
    cells = np.argwhere(np.ones(shape, dtype=bool))
    if len(obstacles) == 0:
        assert np.isinf(got).all()
        return
    d = np.sqrt(((cells[:, None, :] - obstacles[None, :, :]) ** 2).sum(-1)).min(axis=1)
    np.testing.assert_allclose(got.ravel(), 0.25 * d, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("unknown", ["occupied", "free"])
def test_distance_transform_equals_scipy_on_real_maps(real_grid, unknown):
    blocked = real_grid.state == sm.CellState.OCCUPIED
    if unknown == "occupied":
        blocked |= real_grid.state == sm.CellState.UNKNOWN
    want = ndimage.distance_transform_edt(~blocked) * real_grid.resolution
    got = sm.distance_transform(real_grid, unknown=unknown)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-4)
    clamped = sm.distance_transform(real_grid, unknown=unknown, max_distance=0.5)
    assert clamped.max() <= 0.5 and np.array_equal(clamped < 0.5, got < 0.5)


def test_one_memory_budget_holds_where_a_call_names_none(tmp_path, monkeypatch):
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / "lse_arena.yaml")
    need = sm.lut_memory(grid, theta_bins=36, max_range=5.0)
    try:
        sm.set_memory_limit(need - 1)  # the caster, the cast, the map and the image obey it
        with pytest.raises(sm.InvalidArgumentError, match="memory_limit"):
            sm.RayCaster(grid, "lut", max_range=5.0, theta_bins=36)
        with pytest.raises(sm.InvalidArgumentError, match="memory_limit"):
            sm.RayCaster(grid).cast(np.zeros((need // 800 + 1, 3)), np.zeros(100))
        assert sm.RayCaster(grid, "lut", max_range=5.0, theta_bins=36, memory_limit=need).nbytes
        sm.set_memory_limit(1000)
        with pytest.raises(sm.FileFormatError, match="over the limit of 100 "):
            sm.OccupancyGrid.from_yaml(DATA / "maps" / "lse_arena.yaml")
        sm.set_memory_limit(None)
        monkeypatch.setenv("SENSORMODELS_MEMORY_LIMIT", "3G")
        assert sm.memory_limit() == 3 * 1024**3
        monkeypatch.setenv("SENSORMODELS_MEMORY_LIMIT", "lots")
        with pytest.raises(sm.InvalidArgumentError, match="SENSORMODELS_MEMORY_LIMIT: 'lots'"):
            sm.memory_limit()
    finally:
        sm.set_memory_limit(None)


def test_no_case_aborts_the_process_under_a_4_gb_address_space(tmp_path):
    # The four inputs that ended the process (a failed allocation's SIGABRT or the OOM killer),
    # run in a child limited to 4 GB of address space: each is the project's error instead.
    import subprocess
    import sys

    (tmp_path / "m.pgm").write_bytes(b"P5\n200000 200000\n255\n" + bytes(1000))
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    arena = DATA / "maps" / "lse_arena.yaml"
    child = f"""
import resource, numpy as np, sensormodels as sm
resource.setrlimit(resource.RLIMIT_AS, (4 * 1024**3, 4 * 1024**3))
grid = sm.OccupancyGrid.from_yaml({str(arena)!r})
cases = {{
    "cast 1e7 x 180": lambda: sm.RayCaster(grid).cast(np.zeros((10**7, 3)), np.zeros(180)),
    "lut, max_range 1e7": lambda: sm.RayCaster(
        grid, "lut", max_range=1e7, theta_bins=720, memory_limit=2**62
    ),
    "cddt, theta_bins 1e8": lambda: sm.RayCaster(grid, "cddt", theta_bins=10**8),
    "map image 200,000 x 200,000": lambda: sm.OccupancyGrid.from_yaml({str(tmp_path / "m.yaml")!r}),
}}
for name, case in cases.items():
    try:
        case()
        print(name, "built")
    except sm.SensorModelsError as exc:
        print(name, "refused:", type(exc).__name__)
"""
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    assert lines[0] == "cast 1e7 x 180 refused: InvalidArgumentError"
    # The lut's walks stop at the map's size: with the budget lifted it builds within 4 GB.
    assert lines[1] == "lut, max_range 1e7 built"
    assert lines[2] == "cddt, theta_bins 1e8 refused: InvalidArgumentError"
    assert lines[3] == "map image 200,000 x 200,000 refused: FileFormatError"


@pytest.mark.parametrize("method", METHODS)
def test_a_heading_many_turns_out_reads_as_its_reduction(method):
    # Found by fuzzing: lut's bin of a heading near 1e300 rad came out past its table. A
    # heading thousands of turns out reads as the same heading reduced to [0, 2 pi) (up to the
    # approximate casters' tolerance); one beyond any meaning (1e300, -7e15 rad: the casters
    # reduce it differently) still gives a range in [0, max_range].
    grid = sm.OccupancyGrid(np.pad(np.zeros((30, 30), np.int8), 1, constant_values=100), 0.1)
    caster = sm.RayCaster(grid, method, max_range=5.0, theta_bins=64)
    turns = np.array([0.3, 0.3 + 2e4 * np.pi, -2.0 - 2e7 * np.pi])
    rays = np.column_stack([np.full(3, 1.5), np.full(3, 1.2), turns])
    reduced = rays.copy()
    reduced[:, 2] = np.mod(turns, 2 * np.pi)
    tol = 1e-6 if method in ("exact", "marching") else 2.5 * grid.resolution
    np.testing.assert_allclose(caster.cast_rays(rays), caster.cast_rays(reduced), atol=tol)
    wild = caster.cast_rays([[1.5, 1.2, 1e300], [1.5, 1.2, -7e15]])
    assert np.all((wild >= 0) & (wild <= 5.0))
