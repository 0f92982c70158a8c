"""The SLAM benchmark's relation metric (Kümmerle et al. 2009) against a brute-force
computation with homogeneous matrices, and keyed to the raw benchmark logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sensormodels as sm
from conftest import shared
from sensormodels.cli import main
from sensormodels.evaluation.relations import (
    Relations,
    closure_errors,
    key_to_scans,
    own_error,
    read_relations,
    relation_errors,
    score_relations,
)
from sensormodels.scan import key_to_raw


def matrix(p):
    c, s = np.cos(p[2]), np.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0.0, 0.0, 1.0]])


def test_relation_errors_equal_a_brute_force_computation():
    gen = np.random.default_rng(0)
    trajectory = np.column_stack([gen.uniform(-5, 5, (50, 2)), gen.uniform(-np.pi, np.pi, 50)])
    i, j = gen.integers(0, 50, 200), gen.integers(0, 50, 200)
    motion = np.column_stack([gen.normal(0, 1, (200, 2)), gen.uniform(-np.pi, np.pi, 200)])
    t, r = relation_errors(trajectory, i, j, motion)
    for k in range(200):
        estimated = np.linalg.inv(matrix(trajectory[i[k]])) @ matrix(trajectory[j[k]])
        error = np.linalg.inv(matrix(motion[k])) @ estimated
        assert t[k] == pytest.approx(np.hypot(error[0, 2], error[1, 2]), abs=1e-9)
        assert r[k] == pytest.approx(abs(np.arctan2(error[1, 0], error[0, 0])), abs=1e-9)
    # A trajectory that agrees with its relations scores zero.
    exact = np.array(
        [
            np.linalg.solve(matrix(trajectory[a]), matrix(trajectory[b]))
            for a, b in zip(i, j, strict=True)
        ]
    )
    turn = np.arctan2(exact[:, 1, 0], exact[:, 0, 0])
    agree = np.column_stack([exact[:, 0, 2], exact[:, 1, 2], turn])
    t, r = relation_errors(trajectory, i, j, agree)
    assert t.max() < 1e-9 and r.max() < 1e-9


def test_the_relations_own_error_from_their_triangles():
    # Poses of four scans; relations among them, one of them 3 cm and 0.01 rad off.
    poses = {1.0: [0.0, 0.0, 0.0], 2.0: [1.0, 0.5, 0.4], 3.0: [2.0, -0.3, -0.2], 4.0: [0.5, 2, 1]}
    pairs = [(1.0, 2.0), (2.0, 3.0), (1.0, 3.0), (3.0, 4.0), (2.0, 4.0), (1.0, 4.0)]

    def motion(a, b):
        m = np.linalg.solve(matrix(poses[a]), matrix(poses[b]))
        return [m[0, 2], m[1, 2], np.arctan2(m[1, 0], m[0, 0])]

    moves = np.array([motion(a, b) for a, b in pairs])
    moves[2] += [0.03, 0.0, 0.01]  # 1 -> 3
    t1, t2 = (np.array(v) for v in zip(*pairs, strict=True))
    moved, turned = closure_errors(Relations(t1, t2, moves))
    # By brute force over every triple of relations: (1 2 3), (1 2 4), (1 3 4), (2 3 4).
    expected = []
    for x, (a, b) in enumerate(pairs):
        for y, (c, d) in enumerate(pairs):
            if b == c and (a, d) in pairs:
                chained = matrix(moves[x]) @ matrix(moves[y])
                e = np.linalg.solve(matrix(moves[pairs.index((a, d))]), chained)
                expected.append((np.hypot(e[0, 2], e[1, 2]), abs(np.arctan2(e[1, 0], e[0, 0]))))
    assert len(expected) == len(moved) == 4
    np.testing.assert_allclose(sorted(moved), sorted(t for t, _ in expected), atol=1e-12)
    np.testing.assert_allclose(sorted(turned), sorted(r for _, r in expected), atol=1e-12)
    # The two triangles without the bad relation close; the two with it do not.
    assert sorted(turned)[:2] == pytest.approx([0, 0], abs=1e-12)
    assert sorted(turned)[2:] == pytest.approx([0.01, 0.01], abs=1e-12)
    own = own_error(Relations(t1, t2, moves))
    assert own["triangles"] == 4
    assert own["translation_median_m"] == pytest.approx(np.median(moved) / np.sqrt(3))
    assert own["translation_median_m"] > 0.004  # half the triangles off by cm
    with pytest.raises(sm.InvalidArgumentError, match="no three relations close a triangle"):
        own_error(Relations(t1[:2], t2[:2], moves[:2], "two.relations"))


def test_relations_key_to_the_nearest_stamp_and_name_bad_lines(tmp_path):
    stamps = np.array([10.0, 10.5, 11.0002, 12.0])
    rel = Relations(np.array([10.5, 11.0, 13.0]), np.array([12.0, 10.0, 12.0]), np.zeros((3, 3)))
    i, j = key_to_scans(rel, stamps)
    assert list(i) == [1, 2, -1] and list(j) == [3, 0, 3]
    bad = tmp_path / "r.relations"
    bad.write_text("1 2 0 0 0 0 0 0.1\n1 2 0 0 zero 0 0 0.1\n")
    with pytest.raises(sm.FileFormatError, match="line 2"):
        read_relations(bad)


def test_the_raw_intel_log_keys_every_relation():
    raw = sm.read_log(shared("slam-benchmark", "intel.clf.gz"))
    relations = read_relations(shared("slam-benchmark", "intel.relations"))
    assert len(relations) == 2984
    i, j = key_to_scans(relations, raw.stamps)
    assert (i >= 0).all() and (j >= 0).all()
    # The raw odometry scored: every relation; a few cm between nearby scans (median), metres
    # across the loops it drifts around (mean).
    score = score_relations(raw, raw.poses, relations)
    assert score["relations"] == 2984 and score["skipped"] == 0
    error = score["translation_error_m"]
    assert 0.01 < error["median"] < 0.2 and error["mean"] > 1.0


def test_a_corrected_log_keys_to_its_raw_log_scan_by_scan():
    raw = sm.read_log(shared("slam-benchmark", "intel.clf.gz"))
    corrected = sm.read_log(shared("carmen", "intel-corrected.log.gz"))
    index = key_to_raw(corrected, raw)
    assert (index >= 0).all()  # every corrected scan found
    assert np.all(np.diff(index) > 0)  # in the raw log's order
    same = raw.ranges[index] == corrected.ranges
    assert (same | (np.isinf(raw.ranges[index]) & np.isinf(corrected.ranges))).all()


def test_benchmark_relations_on_the_command_line(capsys, tmp_path):
    raw = str(shared("slam-benchmark", "intel.clf.gz"))
    relations = str(shared("slam-benchmark", "intel.relations"))
    corrected = str(shared("carmen", "intel-corrected.log.gz"))
    argv = ["benchmark", "relations", "--relations", relations, "--json"]
    out = tmp_path / "trajectory.txt"
    assert main([*argv[:2], corrected, *argv[2:], "--raw", raw, "--out", str(out)]) == 0
    reference = json.loads(capsys.readouterr().out)
    # --out: one line a raw scan, ipc_timestamp x y theta; the corrected poses where keyed.
    written = np.loadtxt(out)
    raw_log = sm.read_log(raw)
    assert written.shape == (len(raw_log), 4)
    np.testing.assert_allclose(written[:, 0], raw_log.stamps, atol=1e-6)
    keyed = np.isfinite(written[:, 1])
    assert keyed.sum() == 910
    first = sm.read_log(corrected).poses[0]
    np.testing.assert_allclose(written[keyed][0, 1:], first, atol=1e-6)
    # The corrected poses: GMapping's few centimetres, on the relations between its scans.
    assert reference["keyed_scans"] == 910 and reference["relations"] == 90
    assert reference["translation_error_m"]["median"] < 0.1
    assert main([*argv[:2], raw, *argv[2:], "--method", "pairwise", "--pairs", "20"]) == 0
    pairwise = json.loads(capsys.readouterr().out)
    assert pairwise["relations"] == 20 and pairwise["ms_per_scan"] > 0
    for part in (pairwise, *(pairwise[k] for k in ("icp", "fitted_line_icp", "polyline_icp"))):
        assert set(part["translation_error_m"]) >= {"mean", "std", "median", "p95", "max"}
        assert part["translation_error_m"]["median"] < 0.05
    assert pairwise["fitted_line_icp"]["unfitted"] == pairwise["polyline_icp"]["unfitted"] == 0
    # The two estimators, independent in method, agree closer than either to the relations.
    apart = pairwise["matcher_vs_icp"]["translation_m"]["median"]
    assert 0 < apart < pairwise["translation_error_m"]["median"]
    assert main([*argv[:2], raw, *argv[2:], "--method", "pairwise", "--pairs", "0"]) == 2
    assert "--pairs: 0" in capsys.readouterr().err
    assert main([*argv[:2], raw, *argv[2:], "--method", "pairwise", "--out", str(out)]) == 2
    assert "--out: pairwise" in capsys.readouterr().err


def first_scans(folder, count: int):
    """The first ``count`` scans of the raw Intel log, as a log file of their own."""
    import gzip

    lines, scans = [], 0
    with gzip.open(shared("slam-benchmark", "intel.clf.gz"), "rt") as f:
        for line in f:
            lines.append(line)
            scans += line.startswith("FLASER")
            if scans == count:
                break
    part = folder / "part.clf"
    part.write_text("".join(lines))
    return part


def test_laser_odometry_on_a_local_map_scored_by_relations(capsys, tmp_path):
    """The first 1,200 scans of the raw Intel log (the relations among them are scored, the
    rest skipped), matched to a local map of its last 5 keyframes."""
    part = first_scans(tmp_path, 1200)
    relations = str(shared("slam-benchmark", "intel.relations"))
    out = tmp_path / "lo.txt"
    argv = ["benchmark", "relations", str(part), "--relations", relations, "--json"]
    assert main([*argv, "--method", "laser-odometry", "--keyframes", "5", "--out", str(out)]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["keyframes"] == 5 and got["relations"] > 100 and got["ms_per_scan"] > 0
    assert got["translation_error_m"]["mean"] < 0.05
    assert np.loadtxt(out).shape == (1200, 4)
    assert main([*argv, "--method", "laser-odometry", "--keyframes", "0"]) == 2
    assert "--keyframes: 0" in capsys.readouterr().err


def test_localization_on_the_map_scored_by_relations(capsys, tmp_path):
    """The filter tracking the first 1,200 raw Intel scans on the corrected log's map, from
    the corrected log's first pose (raw scan 169)."""
    part = first_scans(tmp_path, 1200)
    corrected = str(shared("carmen", "intel-corrected.log.gz"))
    assert main(["map", "build", corrected, "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    relations = str(shared("slam-benchmark", "intel.relations"))
    argv = ["benchmark", "relations", str(part), "--relations", relations, "--json"]
    argv += ["--method", "localize", "--map", str(tmp_path / "m.yaml")]
    assert main([*argv, "--start-from", corrected]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["first_scan"] == 169 and got["relations"] > 100
    assert got["translation_error_m"]["mean"] < 0.04
    assert main(argv) == 2
    assert "needs --map and --start-from" in capsys.readouterr().err
