"""AMCL parameter files: fit -> file -> localize carries the fitted model exactly, and
``laser_model_type`` is honoured both ways (a file that says beam never gives a field)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import sensormodels as sm
from conftest import DATA
from sensormodels.cli import main
from sensormodels.evaluation import localization as evaluation
from sensormodels.io.amcl import AmclSettings, amcl_parameters, read_amcl, write_amcl

LOG = str(DATA / "carmen" / "intel-corrected.log.gz")


def fields(params):
    """The parameter values of a parameter object (its core copy aside)."""
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params) if f.name != "core"}


@pytest.fixture(scope="module")
def intel_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "m.yaml"
    assert main(["map", "build", LOG, "--out", str(path)]) == 0
    return path


@pytest.fixture
def captured(monkeypatch):
    """The settings and sensor model ``localize`` builds, with the run itself left out."""
    seen = {}

    def fake_run(log, grid, settings, *args, **kwargs):
        seen["settings"] = settings
        seen["model"] = settings.laser.bind(grid)
        return {"converged": True}, np.zeros((len(log), 3))

    monkeypatch.setattr(evaluation, "run_localization", fake_run)
    return seen


@pytest.mark.parametrize("model", ["beam", "likelihood-field"])
def test_fit_file_localize_round_trip_is_exact(model, intel_map, tmp_path, capsys, captured):
    out, nav2 = tmp_path / "params.yaml", tmp_path / "amcl.yaml"
    argv = ["fit", LOG, "--map", str(intel_map), "--model", model, "--json"]
    assert main([*argv, "--out", str(out), "--nav2", str(nav2)]) == 0
    # The fitted model as the command reports it (json keeps every bit of a float).
    info = json.loads(capsys.readouterr().out)
    fitted = info["params"]
    kind = sm.BeamModel if model == "beam" else sm.LikelihoodFieldModel
    assert main(["localize", LOG, "--map", str(intel_map), "--params", str(out)]) == 0
    assert fields(captured["settings"].laser) == fitted  # bit for bit
    assert isinstance(captured["model"], kind)
    capsys.readouterr()
    # nav2's file holds the translation, bit for bit (nav2 mode reads it: test_nav2.py).
    written = yaml.safe_load(nav2.read_text())["amcl"]["ros__parameters"]
    assert {k: written[k] for k in info["nav2"]["params"]} == info["nav2"]["params"]
    # The project's file also carries the filter's settings; nav2's leaves tempering out.
    flat = yaml.safe_load(out.read_text())
    assert flat["laser_model_type"] == model.replace("-", "_") and "tempering" in flat
    assert "tempering" not in yaml.safe_load(nav2.read_text())["amcl"]["ros__parameters"]


def test_a_beam_file_never_gives_a_likelihood_field(intel_map, tmp_path, capsys, captured):
    beam = sm.BeamParams(0.7, 0.1, 0.05, 0.15, 0.08, 0.4, 81.83)
    path = write_amcl(tmp_path / "amcl.yaml", AmclSettings(beam, sm.OdometryMotionModel()))
    # The localize default model is the likelihood field: the file's type wins over it.
    assert main(["localize", LOG, "--map", str(intel_map), "--params", str(path)]) == 0
    assert isinstance(captured["settings"].laser, sm.BeamParams)
    assert isinstance(captured["model"], sm.BeamModel)
    assert captured["model"].params.sigma_hit == 0.08
    # Asking for the field with a beam file is an error naming the key, for every command.
    for command in (["localize"], ["score"]):
        argv = [*command, LOG, "--map", str(intel_map), "--params", str(path)]
        assert main([*argv, "--model", "likelihood-field"]) == 2
        assert "laser_model_type: beam" in capsys.readouterr().err
    with pytest.raises(sm.InvalidArgumentError, match="laser_model_type: beam"):
        read_amcl(path, 30.0, "likelihood_field")


@settings(max_examples=40, deadline=None)
@given(
    w=st.lists(st.floats(0.01, 1.0), min_size=4, max_size=4),
    sigma=st.floats(0.005, 2.0),
    lam=st.floats(0.01, 10.0),
    wrapped=st.booleans(),
)
def test_any_beam_file_reads_as_the_beam_model(tmp_path_factory, w, sigma, lam, wrapped):
    doc = dict(zip(("z_hit", "z_short", "z_max", "z_rand"), w, strict=True))
    doc |= {"laser_model_type": "beam", "sigma_hit": sigma, "lambda_short": lam}
    path = tmp_path_factory.mktemp("f") / "amcl.yaml"
    path.write_text(yaml.safe_dump({"amcl": {"ros__parameters": doc}} if wrapped else doc))
    for model in (None, "beam"):
        got = read_amcl(path, 30.0, model).laser
        assert isinstance(got, sm.BeamParams)
        assert got.sigma_hit == sigma and got.z_hit == pytest.approx(w[0] / sum(w))


def test_field_files_ros1_names_and_missing_type(tmp_path):
    path = tmp_path / "amcl.yaml"
    for kind in ("likelihood_field", "likelihood_field_prob"):
        path.write_text(yaml.safe_dump({"laser_model_type": kind, "sigma_hit": 0.12}))
        got = read_amcl(path, 30.0)
        assert isinstance(got.laser, sm.LikelihoodFieldParams) and got.laser.sigma_hit == 0.12
        # nav2's defaults fill the rest: z_hit 0.5 and z_rand 0.5, 60 beams, alphas 0.2.
        assert got.laser.z_hit == 0.5 and got.max_beams == 60 and got.motion.alpha3 == 0.2
    # ROS 1 amcl's names, and its laser_max_range (-1 = the scan's).
    ros1 = {"laser_model_type": "beam", "laser_sigma_hit": 0.3, "odom_alpha1": 0.7}
    path.write_text(yaml.safe_dump(ros1 | {"laser_max_range": -1.0}))
    got = read_amcl(path, 30.0)
    assert got.laser.sigma_hit == 0.3 and got.motion.alpha1 == 0.7 and got.laser.max_range == 30.0
    path.write_text(yaml.safe_dump({"amcl": {"ros__parameters": {"z_hit": 0.8}}}))
    with pytest.raises(sm.FileFormatError, match="laser_model_type: missing"):
        read_amcl(path, 30.0)
    path.write_text("laser_model_type: sonar\n")
    with pytest.raises(sm.FileFormatError, match="laser_model_type: 'sonar'"):
        read_amcl(path, 30.0)
    # A bad value in the file is the file's fault: FileFormatError naming the file and the key.
    path.write_text("laser_model_type: beam\nsigma_hit: [1, 2]\n")
    with pytest.raises(sm.FileFormatError, match=f"{path}: sigma_hit"):
        read_amcl(path, 30.0)
    path.write_text("laser_model_type: beam\nmax_beams: 2.5\n")  # a count, not truncated
    with pytest.raises(sm.FileFormatError, match="max_beams: 2.5"):
        read_amcl(path, 30.0)
    path.write_text("laser_model_type: beam\nsigma_hit: -0.2\n")  # the model's own check
    with pytest.raises(sm.FileFormatError, match="sigma_hit"):
        read_amcl(path, 30.0)


def test_weights_not_summing_to_one_are_scaled_and_said_so(tmp_path):
    path = tmp_path / "amcl.yaml"
    doc = {"laser_model_type": "beam", "z_hit": 1.0, "z_short": 0.5, "z_max": 0.25, "z_rand": 0.25}
    path.write_text(yaml.safe_dump(doc))
    got = read_amcl(path, 30.0)
    assert (got.laser.z_hit, got.laser.z_short, got.laser.z_rand) == (0.5, 0.25, 0.125)
    assert got.notes == (f"{path}: z_hit + z_short + z_max + z_rand = 2; scaled to sum to 1",)
    path.write_text(yaml.safe_dump(doc | {"z_hit": 0.0}))  # these sum to 1: kept as they are
    assert read_amcl(path, 30.0).notes == ()


def test_presets_serve_both_models_and_nav2_files_are_floats():
    field = read_amcl("nav2-defaults", 30.0)
    beam = read_amcl("nav2-defaults", 30.0, "beam")
    assert isinstance(field.laser, sm.LikelihoodFieldParams) and field.laser.max_distance == 2.0
    assert isinstance(beam.laser, sm.BeamParams) and beam.laser.z_hit == pytest.approx(0.5 / 1.1)
    # The tracking preset's beam model is nav2's, not the field's sigma of 0.1 m.
    tracking = read_amcl("sensormodels-defaults", 30.0, "beam")
    assert tracking.laser.sigma_hit == 0.2 and tracking.tempering == 0.15
    doc = amcl_parameters(beam)["amcl"]["ros__parameters"]
    assert all(
        isinstance(v, float) for k, v in doc.items() if k not in ("laser_model_type", "max_beams")
    )


@pytest.mark.parametrize("style", ["nav2", "ros1", "flat"])
def test_every_style_reads_back_as_written(tmp_path, style):
    motion = sm.OdometryMotionModel(0.01, 0.002, 0.03, 0.004)
    for laser in (
        sm.BeamParams(0.7, 0.1, 0.05, 0.15, 0.08, 0.4, 30.0),
        sm.LikelihoodFieldParams(0.8, 0.2, 0.07, 30.0, 1.5),
    ):
        path = write_amcl(tmp_path / f"{style}.yaml", AmclSettings(laser, motion, 90), style)
        doc = yaml.safe_load(path.read_text())
        back = read_amcl(path, 30.0)
        assert back.laser == laser and back.motion == motion and back.max_beams == 90
        if style == "ros1":
            # ROS 1 amcl's own names, flat, and its odometry model.
            assert doc["laser_z_hit"] == laser.z_hit and doc["odom_alpha3"] == 0.03
            assert doc["laser_max_beams"] == 90 and doc["odom_model_type"] == "diff"
            assert "z_hit" not in doc and "alpha1" not in doc
    with pytest.raises(sm.InvalidArgumentError, match="style: 'ros2'"):
        amcl_parameters(AmclSettings(laser, motion), "ros2")


def test_the_range_law_lives_in_the_flat_file_and_nowhere_nav2_cannot_say_it(tmp_path):
    motion = sm.OdometryMotionModel(0.01, 0.002, 0.03, 0.004)
    law = sm.BeamParams(0.7, 0.1, 0.05, 0.15, 0.03, 0.4, 30.0, sigma_hit_slope=0.008)
    path = write_amcl(tmp_path / "flat.yaml", AmclSettings(law, motion), "flat")
    assert yaml.safe_load(path.read_text())["sigma_hit_slope"] == 0.008
    assert read_amcl(path, 30.0).laser == law
    for style in ("nav2", "ros1"):
        with pytest.raises(sm.InvalidArgumentError, match="sigma_hit_slope of 0.008 has no"):
            write_amcl(tmp_path / f"{style}.yaml", AmclSettings(law, motion), style)
        assert not (tmp_path / f"{style}.yaml").exists()
