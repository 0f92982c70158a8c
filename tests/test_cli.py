"""The command line, run in-process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA
from sensormodels.cli import main


def test_log_info_json(capsys):
    assert main(["log", "info", str(DATA / "carmen" / "intel-corrected.log.gz"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {k: info[k] for k in ("scans", "beams", "range_max", "odometry")} == {
        "scans": 910,
        "beams": 180,
        "range_max": 81.83,
        "odometry": "present",
    }
    assert info["angle_min"] == -1.5707963267948966
    assert abs(info["angle_increment"] - 0.017453292519943295) < 1e-15


def test_map_build_then_info(tmp_path, capsys):
    out = tmp_path / "intel.yaml"
    assert (
        main(
            [
                "map",
                "build",
                str(DATA / "carmen" / "intel-corrected.log.gz"),
                "--resolution",
                "0.1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["map", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    grid = sm.OccupancyGrid.from_yaml(out)
    assert info["resolution"] == 0.1 and (info["width"], info["height"]) == (
        grid.width,
        grid.height,
    )
    assert info["occupied"] > 1000 and info["free"] > 10 * info["occupied"]


def test_demo_writes_map_and_pictures(demo_run):
    out, printed = demo_run
    pictures = ("intel_map.png", "beam_fit.png", "likelihood_field.png", "localization.png")
    for picture in pictures:
        assert (out / picture).stat().st_size > 10_000
    grid = sm.OccupancyGrid.from_yaml(out / "intel_map.yaml")
    assert grid.counts()["occupied"] > 1000
    # Not a terminal: one plain line a fact, none wrapped.
    assert "\nheld-out score: log-likelihood per beam" in printed and "scan-to-map: " in printed
    assert "global localization: " in printed and "first within" in printed
    report = (out / "report.html").read_text()
    # One self-contained page: the four pictures embedded, the comparison as a table.
    assert report.count('src="data:image/png;base64,') == 4 and "Global localization" in report
    assert "<th>model</th>" in report and "nav2 defaults" in report


def test_match_json(capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["match", log, "--scans", "20", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["pairs"] == 20 and set(info["translation_error_m"]) == {"median", "mean", "p95"}
    assert info["translation_error_m"]["median"] < 0.05 and info["ms_per_scan"] > 0
    assert main(["match", log, "--mode", "scan-to-map"]) == 2
    assert "--map" in capsys.readouterr().err


def test_data_errors_exit_3_with_a_message(tmp_path, capsys):
    # A file that cannot be read as what it should be: 3; a usage error: 2 (argparse's too).
    assert main(["map", "info", str(tmp_path / "none.yaml")]) == 3
    assert "none.yaml: map yaml not found" in capsys.readouterr().err
    bad = tmp_path / "bad.log"
    bad.write_text("FLASER 3 1.0\n")
    assert main(["log", "info", str(bad)]) == 3
    assert "bad.log, line 1" in capsys.readouterr().err


def test_fit_intel_log_against_its_own_map(tmp_path, capsys):
    import yaml

    log = DATA / "carmen" / "intel-corrected.log.gz"
    assert (
        main(["map", "build", str(log), "--resolution", "0.05", "--out", str(tmp_path / "m.yaml")])
        == 0
    )
    capsys.readouterr()
    nav2 = tmp_path / "amcl.yaml"
    assert (
        main(
            [
                "fit",
                str(log),
                "--map",
                str(tmp_path / "m.yaml"),
                "--json",
                "--nav2",
                str(nav2),
                "--out",
                str(tmp_path / "p.yaml"),
            ]
        )
        == 0
    )
    info = json.loads(capsys.readouterr().out)
    params = info["params"]
    assert abs(sum(params[k] for k in ("z_hit", "z_short", "z_max", "z_rand")) - 1) < 1e-9
    # EM met its tolerance, but lambda_short ended at the floor of its bracket: not converged.
    assert not info["converged"] and info["at_bounds"] == ["lambda_short"]
    assert info["beams"] == 910 * 180
    # The odometry's alphas, learned on nav2's steps against the corrected poses, in both files.
    motion = info["motion"]
    assert motion["steps"] > 800 and all(0 < motion[f"alpha{k}"] < 0.2 for k in range(1, 5))
    # Most readings are explained by the hit cause, within a few cm of the (in-sample) map.
    assert params["z_hit"] > 0.5 and 0.01 < params["sigma_hit"] < 0.2
    amcl = yaml.safe_load(nav2.read_text())["amcl"]["ros__parameters"]
    # nav2's file holds the translation of the fit into nav2's arithmetic, not the fit's weights;
    # it gives the reference pose more of nav2's weight than the copy would.
    translated = info["nav2"]["params"]
    assert amcl["laser_model_type"] == "beam" and amcl["z_hit"] == translated["z_hit"]
    assert amcl["z_hit"] != params["z_hit"]
    faithful = info["nav2"]["faithfulness"]
    assert faithful["translated"]["mean_log_share"] > faithful["copied"]["mean_log_share"]
    # Nav2 declares these as doubles: an integer would be refused.
    assert all(type(v) is float for k, v in amcl.items() if k != "laser_model_type")
    assert amcl["laser_max_range"] == 81.83
    assert [amcl[f"alpha{k}"] for k in range(1, 5)] == [motion[f"alpha{k}"] for k in range(1, 5)]

    # Scoring: the learned parameters against the AMCL defaults, side by side, in-sample.
    files = [str(tmp_path / "p.yaml"), "nav2-defaults", "ros1-defaults"]
    argv = ["score", str(log), "--map", str(tmp_path / "m.yaml"), "--params", *files]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["held_out"] is False and out["beams"] == 910 * 180
    scores = {s["params"]: s for s in out["scores"]}
    assert list(scores) == files
    learned = scores[files[0]]["log_likelihood_per_beam"]
    assert learned == pytest.approx(info["log_likelihood_per_beam"], abs=1e-9)
    assert learned > scores["ros1-defaults"]["log_likelihood_per_beam"]
    assert learned > scores["nav2-defaults"]["log_likelihood_per_beam"]
    assert scores["nav2-defaults"]["beams"] == 910 * 180
    # Held out: scans 3 mod 4 on a map of the even scans; the learned file still wins there.
    assert main(["score", str(log), "--params", *files, "--held-out", "--json"]) == 0
    held = json.loads(capsys.readouterr().out)
    assert held["held_out"] is True and held["map"] == "built from the even scans"
    assert held["beams"] == 227 * 180  # scans 3, 7, ..., 907
    per = [s["log_likelihood_per_beam"] for s in held["scores"]]
    assert per[0] > per[1] and per[0] > per[2] and per[0] < learned
    assert main(["score", str(log), "--params", "nav2-defaults"]) == 2
    assert "--map: required" in capsys.readouterr().err
    assert main(["score", str(log), "--map", str(tmp_path / "m.yaml"), "--params", "x"]) == 2
    assert "params: x: not a file" in capsys.readouterr().err


def test_fit_refuses_a_log_without_reliable_poses(capsys):
    bag = DATA / "bags" / "laser_scan_matcher_demo.bag"
    assert main(["fit", str(bag), "--map", str(DATA / "maps" / "lse_arena.yaml")]) == 2
    assert "no reliable poses" in capsys.readouterr().err


def test_localize_json(tmp_path, capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["map", "build", log, "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    argv = ["localize", log, "--map", str(tmp_path / "m.yaml"), "--particles", "2000", "--json"]
    gif = ["--gif", str(tmp_path / "cloud.gif"), "--gif-every", "100", "--kld"]
    assert main([*argv, "--plot", str(tmp_path / "traj.png"), *gif]) == 0
    info = json.loads(capsys.readouterr().out)
    asked = {"converged", "converged_at_scan", "rmse_m", "rmse_rad"}
    assert asked <= set(info) and "ms_per_update" not in info  # output reproducible to the byte
    assert info["converged"] and info["rmse_m"] < 0.1
    assert info["particles_median"] == 500  # KLD: a tracked cloud shrinks to the minimum
    assert (tmp_path / "traj.png").stat().st_size > 10_000
    assert (tmp_path / "cloud.gif").read_bytes()[:6] == b"GIF89a"
    # A threshold no fit reaches: half the particles are redrawn after every 10 scans.
    more = ["--params", "nav2-defaults", "--json", "--no-refine", "--relocalize", "100"]
    assert main([*argv[:-1], *more, "--timing"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["ms_per_update"] > 0
    assert info["particles_median"] == 2000 and info["relocalized"] == 910 // 10
    # The scans it happened at: the 10th, 20th, ... (each window of 10 fits starts afresh).
    assert info["relocalized_at_scan"] == list(range(9, 910, 10))
    bag = str(DATA / "bags" / "laser_scan_matcher_demo.bag")
    assert main(["localize", bag, "--map", str(tmp_path / "m.yaml")]) == 2
    assert "no reliable poses" in capsys.readouterr().err


def test_localize_global_alone_converges(tmp_path, capsys):
    # --global and nothing else: the global-start settings are the defaults.
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["map", "build", log, "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    assert main(["localize", log, "--map", str(tmp_path / "m.yaml"), "--global", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["converged"] and info["rmse_m"] < 0.1


def test_localize_refuses_absent_odometry_and_takes_laser_odometry(intel_log, tmp_path, capsys):
    # A CARMEN log whose every ODOM is an anchor equal to the corrected pose: its odometry
    # never moves (absent) while the poses drive.
    path = tmp_path / "no-odom.log"
    lines = []
    for k in range(40):
        r = " ".join(f"{v:.3f}" for v in np.nan_to_num(intel_log.ranges[k], posinf=81.83))
        x, y, t = intel_log.poses[k]
        lines.append(f"FLASER 180 {r} {x} {y} {t} {x} {y} {t} {k}.0 host {k}.0")
        lines.append(f"ODOM {x} {y} {t} 0 0 0 0 host {k}.0")
    path.write_text("\n".join(lines) + "\n")
    grid = tmp_path / "m.yaml"
    assert (
        main(["map", "build", str(DATA / "carmen" / "intel-corrected.log.gz"), "--out", str(grid)])
        == 0
    )
    assert main(["log", "info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["odometry"] == "absent"
    # fit learns no alphas from it, and says why.
    assert main(["fit", str(path), "--map", str(grid), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["motion"] == {
        "not_learned": "the odometry is absent (it never moves)"
    }
    argv = ["localize", str(path), "--map", str(grid), "--json"]
    assert main(argv) == 2
    assert "odometry is absent" in capsys.readouterr().err
    assert main([*argv, "--motion", "laser"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["converged"] and info["rmse_m"] < 0.1


def test_json_output_has_no_nan(capsys):
    from sensormodels.cli import strict_json

    assert strict_json(
        {"a": float("nan"), "b": [1.0, float("inf")], "c": (np.float64(-np.inf),)}
    ) == {
        "a": None,
        "b": [1.0, None],
        "c": [None],
    }


@pytest.mark.parametrize(
    "text",
    [
        "FLASER 3 nan nan nan 0 0 0 0 0 0 1.0 host 1.0\n",  # every reading NaN
        "FLASER 0 0 0 0 0 0 0 1.0 host 1.0\n",  # zero beams
    ],
)
def test_a_log_without_readings_is_an_error_naming_the_file(tmp_path, capsys, text):
    path = tmp_path / "empty.log"
    path.write_text(text)
    assert main(["log", "info", str(path), "--json"]) == 3
    err = capsys.readouterr().err
    assert str(path) in err and "no reading" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("outputs", "message"),
    [
        (["--out", "{map}"], "is --map; not overwritten"),
        (["--out", "{image}"], "is the image of --map"),
        (["--out", "{log}"], "is LOG; not overwritten"),
        (["--out", "{tmp}/a.yaml", "--nav2", "{tmp}/a.yaml"], "also --out's file"),
        (["--plot", "{tmp}/missing/fit.png"], "no folder"),
        (["--out", "{tmp}/a.yaml", "--plot", "{tmp}/fit.xyz"], "expected a file name ending"),
    ],
)
def test_outputs_are_checked_before_the_work(tmp_path, capsys, outputs, message):
    log = tmp_path / "intel.log.gz"
    log.write_bytes((DATA / "carmen" / "intel-corrected.log.gz").read_bytes())
    assert main(["map", "build", str(log), "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    names = {"map": tmp_path / "m.yaml", "image": tmp_path / "m.pgm", "log": log, "tmp": tmp_path}
    before = {p: p.read_bytes() for p in (names["map"], names["image"], log)}
    argv = ["fit", str(log), "--map", str(names["map"])]
    assert main([*argv, *(o.format(**names) for o in outputs)]) == 2
    assert message in capsys.readouterr().err
    assert all(p.read_bytes() == b for p, b in before.items())  # nothing written
    assert not (tmp_path / "a.yaml").exists()


def test_an_output_is_written_whole_or_not_at_all(tmp_path):
    from sensormodels.io.files import atomic

    path = tmp_path / "params.yaml"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")  # an interrupted run, a failing plot
    assert path.read_text() == "old" and sorted(tmp_path.iterdir()) == [path]
    with atomic(path) as tmp:
        assert tmp.parent == path.parent and tmp.suffix == ".yaml"
        tmp.write_text("new")
    assert path.read_text() == "new" and sorted(tmp_path.iterdir()) == [path]
    # A map is its yaml and its image: both land, nothing else.
    grid = sm.OccupancyGrid(np.array([[0, 100], [-1, 0]], dtype=np.int8), 0.1)
    grid.to_yaml(tmp_path / "m.yaml")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["m.pgm", "m.yaml", "params.yaml"]
    # A set of outputs: written twice and then failed, the file is as it was before the set.
    from sensormodels.io.files import all_or_nothing

    with pytest.raises(RuntimeError), all_or_nothing():
        for text in ("first", "second"):
            with atomic(path) as tmp:
                tmp.write_text(text)
            assert path.read_text() == text  # readable within the set
        raise RuntimeError("the third output failed")
    assert path.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == names


def test_a_command_that_fails_leaves_none_of_its_outputs(tmp_path, capsys):
    # fit writes --out and --nav2, then finds --plot impossible (pictures of the beam model
    # only): the new file is removed, the one it replaced put back.
    log = DATA / "carmen" / "intel-corrected.log.gz"
    grid = tmp_path / "m.yaml"
    assert main(["map", "build", str(log), "--resolution", "0.1", "--out", str(grid)]) == 0
    (tmp_path / "params.yaml").write_text("old")
    argv = ["fit", str(log), "--map", str(grid), "--model", "likelihood-field"]
    outputs = ["--out", str(tmp_path / "params.yaml"), "--nav2", str(tmp_path / "amcl.yaml")]
    assert main([*argv, *outputs, "--plot", str(tmp_path / "fit.png")]) == 2
    assert "--plot" in capsys.readouterr().err
    assert (tmp_path / "params.yaml").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml", "params.yaml"]
    # Without the impossible picture both land.
    assert main([*argv, *outputs]) == 0
    assert (tmp_path / "params.yaml").read_text() != "old" and (tmp_path / "amcl.yaml").is_file()


def test_fit_and_localize_print_the_same_bytes_at_any_thread_count(tmp_path):
    import os
    import subprocess
    import sys

    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["map", "build", log, "--out", str(tmp_path / "m.yaml")]) == 0
    run = "import sys; from sensormodels.cli import main; sys.exit(main(sys.argv[1:]))"
    on_map = ["--map", str(tmp_path / "m.yaml"), "--json"]
    commands = {
        "fit": ["fit", log, *on_map],
        "localize": ["localize", log, *on_map, "--particles", "500"],
    }
    for name, argv in commands.items():
        outputs = set()
        for threads in ("1", "1", "2", "2"):
            env = os.environ | {"RAYON_NUM_THREADS": threads}
            done = subprocess.run(
                [sys.executable, "-c", run, *argv], env=env, capture_output=True, check=True
            )
            outputs.add(done.stdout)
        assert len(outputs) == 1, name
        assert json.loads(outputs.pop())  # and it is the command's JSON


def test_fit_on_a_map_the_log_does_not_lie_in_is_an_error(capsys):
    # It exited 0 with a sigma_hit of 3.8 m.
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["fit", log, "--map", str(DATA / "maps" / "lse_arena.yaml")]) == 2
    err = capsys.readouterr().err
    assert "2% of the end points lie within 0.5 m of a wall" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["map", "build", "{log}", "--out", "{tmp}/x.yaml", "--resolution", "1e-5"], "resolution"),
        (["match", "{log}", "--scans", "-1"], "--scans: -1"),
    ],
)
def test_sizes_and_counts_are_checked_before_the_work(tmp_path, capsys, argv, message):
    names = {"log": DATA / "carmen" / "intel-corrected.log.gz", "tmp": tmp_path}
    assert main([a.format(**names) for a in argv]) == 2  # (was a MemoryError, a ValueError)
    err = capsys.readouterr().err
    assert f"error: {message}" in err and "Traceback" not in err


def test_fit_held_out_and_pooled(tmp_path, capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    # Held out: learned on scans 1 mod 4 on a map of the even scans, scored on scans 3 mod 4.
    learned = str(tmp_path / "p.yaml")
    assert main(["fit", log, "--held-out", "--out", learned, "--json"]) == 0
    held = json.loads(capsys.readouterr().out)
    assert held["held_out"] is True and held["maps"] == ["built from the even scans"]
    assert held["beams"] == 228 * 180  # scans 1, 5, ..., 909
    # The held-out figure is score --held-out's of the file written (the same split and map).
    assert main(["score", log, "--params", learned, "--held-out", "--json"]) == 0
    scored = json.loads(capsys.readouterr().out)["scores"][0]["log_likelihood_per_beam"]
    assert held["held_out_log_likelihood_per_beam"] == pytest.approx(scored, abs=1e-12)
    assert main(["fit", log, "--json"]) == 2  # no map, not held out
    assert "--map: required" in capsys.readouterr().err
    # Pooled: one model of two logs (here the log and its copy: the readings twice).
    twin = tmp_path / "twin.log.gz"
    twin.write_bytes(Path(log).read_bytes())
    assert main(["map", "build", log, "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    argv = ["fit", log, str(twin), "--map", str(tmp_path / "m.yaml"), "--json"]
    assert main(argv) == 0
    pooled = json.loads(capsys.readouterr().out)
    assert pooled["logs"] == [log, str(twin)] and pooled["beams"] == 2 * 910 * 180
    assert main(["fit", log, "--map", str(tmp_path / "m.yaml"), "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert pooled["params"]["sigma_hit"] == pytest.approx(alone["params"]["sigma_hit"], rel=1e-7)
    assert "alpha1" in alone["motion"] and "motion" not in pooled
    assert main([*argv, "--nav2", str(tmp_path / "a.yaml")]) == 2
    assert "--nav2: of one log's fit" in capsys.readouterr().err
    three = ["--map", "a.yaml", "--map", "b.yaml", "--map", "c.yaml"]
    assert main(["fit", log, str(twin), *three]) == 2
    assert "--map: 3 maps for 2 logs" in capsys.readouterr().err


def test_fit_learns_the_range_law_and_chooses_it_where_it_wins(tmp_path, capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    runs = {}
    for law in ("constant", "linear", "auto"):
        out = str(tmp_path / f"{law}.yaml")
        argv = ["fit", log, "--held-out", "--sigma-law", law, "--out", out, "--json"]
        assert main(argv) == 0
        runs[law] = json.loads(capsys.readouterr().out)
        # The flat file carries the law; score reads it back and scores what fit did.
        # The field's law: learned from each end point's reading, in the flat file, read back.
    out = str(tmp_path / "field.yaml")
    argv = ["fit", log, "--held-out", "--model", "likelihood-field", "--sigma-law", "auto"]
    assert main([*argv, "--out", out, "--json"]) == 0
    field = json.loads(capsys.readouterr().out)
    scores = field["sigma_law_scores"]
    assert field["sigma_law"] == max(scores, key=scores.get) == "linear"
    assert field["params"]["sigma_hit_slope"] > 0.001
    assert main(["score", log, "--params", out, "--held-out", "--json"]) == 0
    scored = json.loads(capsys.readouterr().out)["scores"][0]["log_likelihood_per_beam"]
    assert field["held_out_log_likelihood_per_beam"] == pytest.approx(scored, abs=1e-12)
    assert main([*argv, "--nav2", str(tmp_path / "n.yaml")]) == 0  # translated: no slope there
    capsys.readouterr()


def test_localize_by_velocities_is_refused_where_the_log_reports_none(tmp_path, capsys):
    log = str(DATA / "carmen" / "intel-corrected.log.gz")
    assert main(["map", "build", log, "--out", str(tmp_path / "m.yaml")]) == 0
    capsys.readouterr()
    argv = ["localize", log, "--map", str(tmp_path / "m.yaml")]
    assert main([*argv, "--motion", "velocity"]) == 2
    assert "reports no velocities (none, or zeros)" in capsys.readouterr().err
    assert main([*argv, "--velocity-scale", "1", "2"]) == 2
    assert "--velocity-scale: of --motion velocity" in capsys.readouterr().err
    assert main([*argv, "--motion", "velocity", "--velocity-scale", "nan", "1"]) == 2
    assert "expected two finite factors" in capsys.readouterr().err
    assert main(["log", "info", log, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["velocities"] == "absent" and "velocity_scale" not in info
