"""The command line, run in-process."""

from __future__ import annotations

import json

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
        "odometry": True,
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


def test_demo_writes_map_and_picture(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--data", str(DATA)]) == 0
    assert (tmp_path / "intel_map.png").stat().st_size > 10_000
    grid = sm.OccupancyGrid.from_yaml(tmp_path / "intel_map.yaml")
    assert grid.counts()["occupied"] > 1000


def test_errors_exit_2_with_a_message(tmp_path, capsys):
    assert main(["map", "info", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml: map yaml not found" in capsys.readouterr().err
    bad = tmp_path / "bad.log"
    bad.write_text("FLASER 3 1.0\n")
    assert main(["log", "info", str(bad)]) == 2
    assert "bad.log, line 1" in capsys.readouterr().err
