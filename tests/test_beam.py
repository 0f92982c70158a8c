"""The beam model's densities ([PR] Table 6.1): normalisation, log space, sampling."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import sensormodels as sm


@st.composite
def models(draw, point_mass=None):
    w = np.array([draw(st.floats(0.0, 1.0)) for _ in range(4)]) + 1e-3
    max_range = draw(st.floats(2.0, 40.0))
    z_small = (
        None
        if (point_mass if point_mass is not None else draw(st.booleans()))
        else draw(st.floats(0.01, 0.5))
    )
    return sm.BeamParams(
        *(w / w.sum()),
        sigma_hit=draw(st.floats(0.02, 2.0)),
        lambda_short=draw(st.floats(0.05, 5.0)),
        max_range=max_range,
        z_small=z_small,
        sigma_hit_slope=draw(st.sampled_from([0.0, 0.0, 0.004, 0.05])),
        normalize=True,
    )


def integral(model, z_exp):
    """Integral over [0, max_range] on a grid refined around z* and the max part."""
    r, sigma = model.max_range, float(model.sigma([z_exp])[0])
    # Break the grid where the density jumps: z* (end of p_short) and the max part.
    edges = [
        0.0,
        max(z_exp - 8 * sigma, 0.0),
        z_exp,
        min(z_exp + 8 * sigma, r),
        r,
    ]
    if model.z_small is not None:
        edges.append(r - model.z_small)
    edges = np.unique(np.clip(edges, 0.0, r))
    total = 0.0
    for a, b in pairwise(edges):
        z = np.linspace(a, b, 20_001)
        inner = z.copy()
        # Evaluate just inside each piece: the density jumps at its ends (z*, max_range).
        inner[0], inner[-1] = np.nextafter(a, b), np.nextafter(b, a)
        total += np.trapezoid(model.pdf(inner, z_exp), z)
    if model.z_small is None:
        total += model.z_max  # the point mass at max_range
    return total


@settings(max_examples=40, deadline=None)
@given(model=models(), where=st.floats(0.01, 1.0))
def test_density_integrates_to_one(model, where):
    z_exp = where * model.max_range
    assert integral(model, z_exp) == pytest.approx(1.0, abs=2e-3)


@settings(max_examples=40, deadline=None)
@given(model=models(), z=st.floats(0.0, 60.0), where=st.floats(0.0, 1.0))
def test_logpdf_is_log_of_pdf(model, z, where):
    z_exp = where * model.max_range
    logp, p = model.logpdf(z, z_exp), model.pdf(z, z_exp)
    assert not np.isnan(logp)
    if 0 < p < np.inf:  # the density exceeds the largest double where z* is near 0
        assert logp == pytest.approx(np.log(p), rel=1e-12, abs=1e-12)
        weighted = sum(
            w * c for w, c in zip(model.weights, model.components(z, z_exp).values(), strict=True)
        )
        assert p == pytest.approx(weighted, rel=1e-9, abs=1e-300)


def test_log_density_is_finite_where_the_density_underflows():
    model = sm.BeamParams(0.9, 0.1, 0.0, 0.0, sigma_hit=0.01, lambda_short=1.0, max_range=20.0)
    assert model.pdf(15.0, 1.0) == 0.0
    assert np.isfinite(model.logpdf(15.0, 1.0)) and model.logpdf(15.0, 1.0) < -1e5


def test_max_readings_and_invalid_readings():
    model = sm.BeamParams(
        0.6, 0.1, 0.1, 0.2, sigma_hit=0.2, lambda_short=0.5, max_range=10.0, z_small=None
    )
    # +inf, max_range and beyond are all max readings: the point mass plus nothing else.
    np.testing.assert_allclose(model.pdf([np.inf, 10.0, 81.83], 4.0), 0.1 + 0.0, rtol=1e-12)
    assert model.logpdf(np.nan, 4.0) == -np.inf and model.logpdf(-1.0, 4.0) == -np.inf
    narrow = sm.BeamParams(
        0.6, 0.1, 0.1, 0.2, sigma_hit=0.2, lambda_short=0.5, max_range=10.0, z_small=0.05
    )
    assert narrow.logpdf(np.inf, 4.0) == pytest.approx(model.logpdf(np.inf, 4.0) - np.log(0.05))


def test_broadcasting_and_components():
    model = sm.BeamParams(0.7, 0.1, 0.05, 0.15, sigma_hit=0.2, lambda_short=0.5, max_range=10.0)
    z = np.linspace(0, 10, 7)[:, None]
    z_exp = np.array([1.0, 3.0, 5.0])
    assert model.logpdf(z, z_exp).shape == (7, 3)
    c = model.components(2.0, 3.0)
    # Exact values: the truncated Gaussian and exponential by hand.
    mass = stats.norm.cdf(10, 3, 0.2) - stats.norm.cdf(0, 3, 0.2)
    assert c["hit"] == pytest.approx(stats.norm.pdf(2.0, 3.0, 0.2) / mass, rel=1e-12)
    assert c["short"] == pytest.approx(0.5 * np.exp(-1.0) / (1 - np.exp(-1.5)), rel=1e-12)
    assert c["rand"] == pytest.approx(0.1) and c["max"] == 0.0


@pytest.mark.parametrize(("z_exp", "slope"), [(0.8, 0.0), (3.0, 0.0), (9.5, 0.0), (9.5, 0.05)])
def test_samples_pass_a_ks_test_against_the_pdf(z_exp, slope):
    model = sm.BeamParams(
        0.6, 0.15, 0.1, 0.15, 0.3, 0.7, max_range=10.0, z_small=0.2, sigma_hit_slope=slope
    )
    samples = model.sample(np.full(20_000, z_exp), rng=1)
    grid = np.sort(np.concatenate([np.linspace(0, 10, 200_001), [z_exp]]))
    dens = model.pdf(np.minimum(grid, np.nextafter(10.0, 0)), z_exp)
    cdf = np.concatenate([[0.0], np.cumsum((dens[1:] + dens[:-1]) / 2 * np.diff(grid))])
    cdf /= cdf[-1]
    result = stats.kstest(samples, lambda x: np.interp(x, grid, cdf))
    assert result.pvalue > 1e-3
    assert (samples >= 0).all() and (samples <= 10).all()


def test_point_mass_samples_and_causes_shares():
    model = sm.BeamParams(
        0.5, 0.2, 0.2, 0.1, sigma_hit=0.1, lambda_short=1.0, max_range=8.0, z_small=None
    )
    s = model.sample(np.full(100_000, 4.0), rng=np.random.default_rng(7))
    assert np.mean(s == 8.0) == pytest.approx(0.2, abs=0.005)
    assert np.mean(np.abs(s - 4.0) < 0.5) == pytest.approx(0.5 + 0.2 * 0.0 + 0.1 / 8, abs=0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sigma_hit": 0.0}, "sigma_hit: 0"),
        ({"lambda_short": -1.0}, "lambda_short: -1"),
        ({"max_range": 0.0}, "max_range: 0"),
        ({"z_hit": 0.5}, "expected 1"),
        ({"z_hit": -0.1, "z_rand": 0.55}, "z_hit: -0.1"),
        ({"z_small": 20.0}, "z_small: 20"),
    ],
)
def test_bad_parameters_are_named(kwargs, match):
    base = {
        "z_hit": 0.7,
        "z_short": 0.1,
        "z_max": 0.05,
        "z_rand": 0.15,
        "sigma_hit": 0.2,
        "lambda_short": 0.5,
        "max_range": 10.0,
    }
    with pytest.raises(sm.InvalidArgumentError, match=match):
        sm.BeamParams(**{**base, **kwargs})


def test_normalize_on_request():
    model = sm.BeamParams(
        7, 1, 0.5, 1.5, sigma_hit=0.2, lambda_short=0.5, max_range=10.0, normalize=True
    )
    np.testing.assert_allclose(model.weights, [0.7, 0.1, 0.05, 0.15])


def test_scan_log_likelihood_fuses_ray_casting_and_the_density():
    grid = sm.OccupancyGrid.from_yaml(
        __import__("conftest").DATA / "maps" / "willow-full-0.05.yaml"
    )
    caster = sm.RayCaster(grid, "exact", max_range=12.0)
    model = sm.BeamParams(
        0.8, 0.05, 0.05, 0.1, sigma_hit=0.1, lambda_short=0.5, max_range=12.0, z_small=None
    )
    rng = np.random.default_rng(5)
    free = np.argwhere(grid.state == sm.CellState.FREE)[rng.integers(0, 10**9, 20) % 100_000]
    poses = np.column_stack(
        [(free[:, 1] + 0.5) * 0.05, (free[:, 0] + 0.5) * 0.05, rng.uniform(-np.pi, np.pi, 20)]
    )
    angles = np.linspace(-2.0, 2.0, 61)
    truth = caster.cast(poses[:1], angles)[0]
    ranges = model.sample(truth, rng)
    ranges[3], ranges[7], ranges[9] = np.nan, -np.inf, np.inf
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=12.0)
    got = sm.BeamModel(model, caster).log_likelihood(scan, poses)
    # Reference: ray cast, then the density, summed over the scored beams.
    keep = np.array([k not in (3, 7) for k in range(61)])
    z_star = caster.cast(poses, angles)
    want = model.logpdf(np.where(np.isinf(ranges), np.inf, ranges)[keep], z_star[:, keep]).sum(
        axis=1
    )
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert np.argmax(got) == 0  # the pose the scan was sampled at explains it best
    np.testing.assert_allclose(
        sm.BeamModel(model, caster).log_likelihood(scan, poses, tempering=0.25), 0.25 * got
    )
    few = sm.BeamModel(model, caster).log_likelihood(scan, poses, max_beams=10)
    idx = np.flatnonzero(keep)[np.linspace(0, keep.sum() - 1, 10).round().astype(int)]
    np.testing.assert_allclose(
        few,
        model.logpdf(np.where(np.isinf(ranges), np.inf, ranges)[idx], z_star[:, idx]).sum(axis=1),
        rtol=1e-12,
    )
    with pytest.raises(sm.InvalidArgumentError, match="tempering"):
        sm.BeamModel(model, caster).log_likelihood(scan, poses, tempering=0.0)


def test_nav2_weights_follow_nav2_amcl_sensor_function():
    # A corridor: free row between two occupied rows, a wall at column 10 (cells of 1 m).
    data = np.zeros((3, 12), dtype=np.int8)
    data[0, :] = data[2, :] = 100
    data[:, 10:] = 100
    grid = sm.OccupancyGrid(data, 1.0)
    caster = sm.RayCaster(grid, "bresenham", max_range=20.0, unknown="occupied", off_map="hit")
    model = sm.BeamParams(0.5, 0.2, 0.1, 0.2, sigma_hit=0.5, lambda_short=0.3, max_range=20.0)
    # AMCL puts (2.0, 1.0) in cell (2, 1) (it rounds, a half-cell shift), facing +x: its
    # cell-centre range to the wall at column 10 is 10 - 2 = 8 cells.
    pose = [[2.0, 1.0, 0.0]]
    assert caster.cast(pose, [0.0])[0, 0] == 8.0
    scan = sm.LaserScan(
        ranges=[7.0, 8.0, 9.0, 20.0, 0.01],
        angle_min=0.0,
        angle_increment=1e-9,
        range_min=0.05,
        range_max=20.0,
    )
    # Every beam points at the wall (a 1e-9 rad fan); max_beams=5 keeps all five.
    got = sm.BeamModel(model, caster).nav2_weights(scan, pose, max_beams=5)

    def pz(z):
        d = z - 8.0
        p = 0.5 * np.exp(-d * d / (2 * 0.25))
        p += 0.2 * 0.3 * np.exp(-0.3 * z) if d < 0 else 0.0
        p += 0.1 if z == 20.0 else 0.0
        p += 0.2 / 20.0 if z < 20.0 else 0.0
        return p

    # The 0.01 m reading is below range_min: nav2 turns it into a max reading.
    want = 1.0 + sum(pz(z) ** 3 for z in (7.0, 8.0, 9.0, 20.0, 20.0))
    assert got[0] == pytest.approx(want, rel=1e-12)
    # No pose, no weight; nav2 keeps every (max_beams - 1)-th beam: a count, not 2.5.
    beam = sm.BeamModel(model, caster)
    assert np.isnan(beam.nav2_weights(scan, [[np.nan, 1.0, 0.0]], max_beams=5)).all()
    for bad in (1, 2.5):
        with pytest.raises(sm.InvalidArgumentError, match="max_beams"):
            beam.nav2_weights(scan, pose, max_beams=bad)


def _scored_world(method="exact", bins=None):
    grid = sm.OccupancyGrid.from_yaml(
        __import__("conftest").DATA / "maps" / "willow-full-0.05.yaml"
    )
    kw = {"theta_bins": bins} if bins else {}
    caster = sm.RayCaster(grid, method, max_range=12.0, **kw)
    model = sm.BeamParams(0.8, 0.05, 0.05, 0.1, sigma_hit=0.1, lambda_short=0.5, max_range=12.0)
    rng = np.random.default_rng(9)
    free = np.argwhere(grid.state == sm.CellState.FREE)[rng.integers(0, 10**9, 300) % 100_000]
    poses = np.column_stack(
        [
            (free[:, 1] + rng.uniform(0, 1, 300)) * 0.05,
            (free[:, 0] + rng.uniform(0, 1, 300)) * 0.05,
            rng.uniform(-np.pi, np.pi, 300),
        ]
    )
    poses[:100] += rng.normal(0, 3.0, (100, 3))  # some in walls, unknown space or off the map
    angles = np.linspace(-np.pi, np.pi, 181)
    ranges = model.sample(caster.cast(poses[-1:], angles)[0], rng)
    scan = sm.LaserScan.from_angles(ranges, angles, range_min=0.0, range_max=12.0)
    return grid, caster, model, poses, scan


def test_table_mode_is_within_its_bound_of_the_exact_density():
    _, caster, model, poses, scan = _scored_world()
    exact = sm.BeamModel(model, caster).log_likelihood(scan, poses)
    table = sm.BeamModel(model, caster, density="table").log_likelihood(scan, poses)
    # Per beam within the hit part's delta^2 / (4 sigma^2) = 1/64, with slack for the edges
    # (the short cause's jump, z* near 0) that a few beams of a scan straddle.
    assert np.median(np.abs(table - exact)) / len(scan) < 1 / 64
    assert np.max(np.abs(table - exact)) / len(scan) < 0.05
    # The table ranks poses as the exact density does.
    assert stats.spearmanr(table, exact).statistic > 0.999
    assert model.table().delta == pytest.approx(0.025)
    assert model.table() is model.table()  # cached


def test_lut_and_table_fused_loop_agrees_with_cast_then_density():
    _, caster, model, poses, scan = _scored_world("lut", bins=90)
    fused = sm.BeamModel(model, caster, density="table").log_likelihood(scan, poses)
    # Reference: the lut's ranges, then the exact density beam by beam.
    reference = model.logpdf(scan.ranges, caster.cast(poses, scan.angles)).sum(axis=1)
    # The table's bound per beam, with slack for the f32 sums and the few beams at its edges.
    assert np.median(np.abs(fused - reference)) / len(scan) < 1 / 64
    assert np.max(np.abs(fused - reference)) / len(scan) < 0.05
    assert stats.spearmanr(fused, reference).statistic > 0.999


def test_beam_skip_follows_nav2s_rule():
    _, caster, model, poses, scan = _scored_world()
    cloud = poses[200:]  # free poses
    skipping = sm.BeamModel(model, caster, beam_skip=True)
    got = skipping.log_likelihood(scan, cloud)
    counts = skipping.counts(scan, poses=cloud)
    z_star = caster.cast(cloud, scan.angles)
    z = np.minimum(scan.ranges, 12.0)
    agree = np.abs(z - z_star) <= 0.5
    used = agree.mean(axis=0) >= 0.3
    if (~used).sum() > 0.9 * len(scan):
        used[:] = True
    want = model.logpdf(scan.ranges, z_star)[:, used].sum(axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert counts["skipped_by_poses"] == (~used).sum() > 0
    assert counts["scored"] == used.sum()
    # All poses lost: more than 90 % of the beams would go, so none does.
    lost = sm.BeamModel(model, caster, beam_skip=(0.0, 1.0, 0.9)).log_likelihood(scan, poses[:100])
    np.testing.assert_allclose(lost, sm.BeamModel(model, caster).log_likelihood(scan, poses[:100]))
    with pytest.raises(sm.InvalidArgumentError, match="beam_skip_threshold"):
        sm.BeamModel(model, caster, beam_skip=(0.5, 1.5, 0.9)).log_likelihood(scan, cloud)
    with pytest.raises(sm.InvalidArgumentError, match="density"):
        sm.BeamModel(model, caster, density="fast").log_likelihood(scan, cloud)


def test_nan_poses_score_nan_in_every_mode():
    _, caster, model, poses, scan = _scored_world("lut", bins=90)
    bad = poses[:3].copy()
    bad[1, 0] = np.nan
    for density in ("exact", "table"):
        got = sm.BeamModel(model, caster, density=density).log_likelihood(scan, bad)
        assert np.isnan(got[1]) and np.isfinite(got[[0, 2]]).all()
