"""Every public function, constructor and method with each of its arguments replaced in turn by
each of twelve bad values (None, a string, NaN, inf, -1, 0, 2.5, 1e308, a complex number, an
empty array, a (2, 2, 2) array, an object array). Writes ``docs/bad_arguments.md``: a row per
(callable, argument), a column per bad value, each cell what the call answered.

Run from the repository root: ``python docs/bad_arguments.py``. Like ``docs/bad_inputs.py``, it
runs under an address-space limit of 4 GiB (``--address-space 0`` for none) and gives each call
20 s. A cell is ``E`` (the project's own error, naming the argument), ``F`` (FileNotFoundError
naming the path: the documented answer for a missing file), ``·`` (a result: the value
has a meaning there, such as a negative angle or ``rng=None``), or a finding: ``✗`` and the
exception's type (anything else raised), ``W`` (a result with a warning) or ``T`` (over 20 s).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import enum
import inspect
import resource
import signal
import sys
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

import sensormodels as sm
from sensormodels.localization import MonteCarloLocalization

sys.path.insert(0, str(Path(__file__).parent))
from _logs import ROOT

BAD: list[tuple[str, object]] = [
    ("None", None),
    ("'x'", "x"),
    ("nan", float("nan")),
    ("inf", float("inf")),
    ("-1", -1),
    ("0", 0),
    ("2.5", 2.5),
    ("1e308", 1e308),
    ("1j", 1j),
    ("[]", np.empty(0)),
    ("(2,2,2)", np.zeros((2, 2, 2))),
    ("object", np.array([object()], dtype=object)),
]
SECONDS = 20

#: Public callables left out, and why.
EXEMPT = {
    "*.log_parts": "the contract's hook a sensor model implements (models/contract.py): "
    "log_likelihood calls it on arguments it has checked; not an entry point",
    "*.measurement": "the class of the model's measurement, swept under its own name",
    "callables without arguments": "nothing to replace (counts(), classify(), ...)",
}


@dataclass
class Specimen:
    """A valid call: ``call(**args)`` returns; each argument is then replaced in turn."""

    name: str
    call: Callable[..., object]
    args: dict[str, object]


@cache
def grid() -> sm.OccupancyGrid:
    data = np.zeros((40, 40), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return sm.OccupancyGrid(data, 0.05)


@cache
def scan() -> sm.LaserScan:
    return sm.LaserScan(np.full(30, 0.8), -1.5, 0.1, 0.0, 5.0)


@cache
def beam() -> sm.BeamParams:
    return sm.BeamParams(0.7, 0.1, 0.1, 0.1, 0.05, 1.0, 5.0)


@cache
def field_params() -> sm.LikelihoodFieldParams:
    return sm.LikelihoodFieldParams(0.9, 0.1, 0.1, 5.0, 1.0)


@cache
def log() -> sm.ScanLog:
    n = 5
    return sm.ScanLog(
        np.full((n, 30), 0.8), -1.5, 0.1, 0.0, 5.0, np.arange(n, dtype=float),
        poses=np.tile([1.0, 1.0, 0.0], (n, 1)),
    )  # fmt: skip


@cache
def landmarks() -> sm.LandmarkMap:
    return sm.LandmarkMap.from_arrays([[2.0, 1.0], [0.0, 3.0]])


@cache
def ring() -> sm.SonarRing:
    return sm.SonarRing.uniform(8, max_range=5.0)


@cache
def cone() -> sm.SonarCone:
    return sm.SonarCone(grid(), 0.3, 5.0)


POSE = np.array([[1.0, 1.0, 0.3]])
POSES = np.array([[1.0, 1.0, 0.3], [0.9, 1.1, -0.2]])
Z = np.array([0.5, 1.0, 4.9])


def specimens() -> list[Specimen]:
    """One valid call of every public callable the package exports, and of their methods."""
    g, s, b, f = grid(), scan(), beam(), field_params()
    caster = sm.RayCaster(g, max_range=5.0)
    field = sm.LikelihoodFieldModel(g, f)
    model = sm.BeamModel(b, caster)
    odom = sm.OdometryMotionModel()
    vel = sm.VelocityMotionModel()
    lm = sm.LandmarkModel(landmarks(), sm.LandmarkParams())
    sonar_scan = sm.SonarScan(np.full(8, 1.0), ring())
    sonar = sm.SonarBeamModel(sm.SonarBeamParams(b), cone())
    features = np.array([[1.4, 0.5, 0.0, 0.0]])
    encoder = sm.WheelEncoderModel()
    local = sm.LocalMap.cut(g, [1.0, 1.0, 0.0], 1.0)
    S = Specimen
    return [
        S(
            "OccupancyGrid",
            sm.OccupancyGrid,
            {"data": np.zeros((4, 4), np.int8), "resolution": 0.1, "origin": (0, 0, 0)},
        ),
        S(
            "OccupancyGrid.from_probability",
            sm.OccupancyGrid.from_probability,
            {"probability": np.full((4, 4), 0.5), "resolution": 0.1},
        ),
        S("OccupancyGrid.world_to_cell", g.world_to_cell, {"xy": [[0.5, 0.5]]}),
        S("OccupancyGrid.cell_to_world", g.cell_to_world, {"cells": [[1, 2]]}),
        S("OccupancyGrid.contains", g.contains, {"cells": [[1, 2]]}),
        S(
            "LaserScan",
            sm.LaserScan,
            {
                "ranges": np.ones(3),
                "angle_min": -0.1,
                "angle_increment": 0.1,
                "range_min": 0.0,
                "range_max": 5.0,
            },
        ),
        S(
            "LaserScan.from_angles",
            sm.LaserScan.from_angles,
            {"ranges": np.ones(3), "angles": [-0.1, 0.0, 0.1]},
        ),
        S("classify", sm.classify, {"ranges": Z, "range_min": 0.0, "range_max": 5.0}),
        S(
            "end_points",
            sm.end_points,
            {
                "ranges": np.ones((1, 3)),
                "angles": [-0.1, 0.0, 0.1],
                "poses": POSE,
                "sensor_pose": (0, 0, 0),
            },
        ),
        S("compose", sm.compose, {"a": POSE, "b": POSE}),
        S("relative", sm.relative, {"a": POSE, "b": POSE}),
        S("inverse", sm.inverse, {"p": POSE}),
        S("wrap_angle", sm.wrap_angle, {"angle": [4.0]}),
        S(
            "RayCaster",
            sm.RayCaster,
            {
                "grid": g,
                "method": "lut",
                "max_range": 5.0,
                "theta_bins": 16,
                "memory_limit": 1 << 26,
            },
        ),
        S(
            "RayCaster.cast",
            caster.cast,
            {"poses": POSES, "angles": [0.0, 1.0], "sensor_pose": (0, 0, 0)},
        ),
        S("RayCaster.cast_rays", caster.cast_rays, {"rays": POSES}),
        S(
            "distance_transform",
            sm.distance_transform,
            {"grid": g, "unknown": "occupied", "max_distance": 1.0},
        ),
        S("lut_memory", sm.lut_memory, {"grid": g, "theta_bins": 16, "max_range": 5.0}),
        S("memory_limit", sm.memory_limit, {"given": 1 << 30}),
        S(
            "BeamParams",
            sm.BeamParams,
            {
                "z_hit": 0.7,
                "z_short": 0.1,
                "z_max": 0.1,
                "z_rand": 0.1,
                "sigma_hit": 0.05,
                "lambda_short": 1.0,
                "max_range": 5.0,
            },
        ),
        S("BeamParams.logpdf", b.logpdf, {"z": Z, "z_exp": Z}),
        S("BeamParams.sample", b.sample, {"z_exp": Z, "rng": 1}),
        S("BeamParams.table", b.table, {"delta": 0.05, "memory_limit": 1 << 26}),
        S(
            "BeamParams.fit",
            sm.BeamParams.fit,
            {"z": np.tile(Z, 50), "z_exp": np.tile(Z, 50), "max_range": 5.0, "sigma_law": "linear"},
        ),
        S("BeamModel", sm.BeamModel, {"params": b, "caster": caster, "density": "exact"}),
        S(
            "BeamModel.log_likelihood",
            model.log_likelihood,
            {
                "measurement": s,
                "poses": POSES,
                "sensor_pose": (0, 0, 0),
                "max_beams": 10,
                "tempering": 1.0,
            },
        ),
        S(
            "BeamModel.nav2_weights",
            model.nav2_weights,
            {"scan": s, "poses": POSES, "max_beams": 10},
        ),
        S(
            "LikelihoodFieldParams",
            sm.LikelihoodFieldParams,
            {"z_hit": 0.9, "z_rand": 0.1, "sigma_hit": 0.1, "max_range": 5.0, "max_distance": 1.0},
        ),
        S(
            "LikelihoodFieldParams.fit",
            sm.LikelihoodFieldParams.fit,
            {
                "distances": np.linspace(0, 0.5, 100),
                "max_range": 5.0,
                "max_distance": 1.0,
                "ranges": np.linspace(0.5, 4.5, 100),
                "sigma_law": "linear",
            },
        ),
        S(
            "LikelihoodFieldModel",
            sm.LikelihoodFieldModel,
            {"grid": g, "params": f, "unknown": "free", "off_map": "far"},
        ),
        S(
            "LikelihoodFieldModel.log_likelihood",
            field.log_likelihood,
            {"measurement": s, "poses": POSES, "max_beams": 10, "tempering": 1.0},
        ),
        S(
            "LikelihoodFieldModel.nav2_weights",
            field.nav2_weights,
            {"scan": s, "poses": POSES, "max_beams": 10},
        ),
        S(
            "LikelihoodFieldModel.value_and_gradient",
            field.value_and_gradient,
            {"scan": s, "pose": [1.0, 1.0, 0.3]},
        ),
        S(
            "OdometryMotionModel",
            sm.OdometryMotionModel,
            {"alpha1": 0.1, "alpha2": 0.1, "alpha3": 0.1, "alpha4": 0.1},
        ),
        S(
            "OdometryMotionModel.sample",
            odom.sample,
            {"poses": POSES, "motion": [0.1, 0, 0], "rng": 1},
        ),
        S(
            "OdometryMotionModel.logpdf",
            odom.logpdf,
            {"before": POSES, "after": POSES + 0.01, "motion": [0.01, 0.01, 0.01]},
        ),
        S("VelocityMotionModel", sm.VelocityMotionModel, {"alpha1": 0.1, "alpha2": 0.01}),
        S(
            "VelocityMotionModel.sample",
            vel.sample,
            {"poses": POSES, "control": (0.5, 0.1), "dt": 0.1, "rng": 1},
        ),
        S(
            "VelocityMotionModel.logpdf",
            vel.logpdf,
            {"before": POSES, "after": POSES + 0.01, "control": (0.1, 0.1), "dt": 0.1},
        ),
        S(
            "WheelEncoderModel",
            sm.WheelEncoderModel,
            {"ticks_per_revolution": 2048.0, "wheel_radius": 0.05, "wheel_base": 0.3},
        ),
        S("WheelEncoderModel.odometry", encoder.odometry, {"ticks": [[100, 120]]}),
        S("LandmarkMap.from_arrays", sm.LandmarkMap.from_arrays, {"xy": [[2.0, 1.0]], "ids": [7]}),
        S(
            "LandmarkParams",
            sm.LandmarkParams,
            {"sigma_range": 0.1, "sigma_bearing": 0.05, "kind": "range-bearing"},
        ),
        S(
            "LandmarkModel.log_likelihood",
            lm.log_likelihood,
            {"measurement": features, "poses": POSES},
        ),
        S("LandmarkModel.sample_poses", lm.sample_poses, {"features": features, "n": 10, "rng": 1}),
        S("SonarRing.uniform", sm.SonarRing.uniform, {"n": 8, "radius": 0.2, "max_range": 5.0}),
        S("SonarScan", sm.SonarScan, {"ranges": np.full(8, 1.0), "ring": ring()}),
        S(
            "SonarCone",
            sm.SonarCone,
            {"grid": g, "opening": 0.3, "max_range": 5.0, "theta_bins": 8},
        ),
        S("SonarCone.cast", cone().cast, {"poses": POSES, "mounts": [[0, 0, 0]]}),
        S(
            "SonarBeamModel.log_likelihood",
            sonar.log_likelihood,
            {"measurement": sonar_scan, "poses": POSES},
        ),
        S(
            "RingSimulator.simulate",
            sm.RingSimulator(g, ring()).simulate,
            {"poses": POSES, "schedule": "sequential", "rng": 1},
        ),
        S(
            "speed_of_sound",
            sm.speed_of_sound,
            {"temperature_c": 20.0, "relative_humidity": 0.5, "pressure_pa": 101325.0},
        ),
        S("time_of_flight", sm.time_of_flight, {"d": Z, "medium": "air"}),
        S("time_of_flight_range", sm.time_of_flight_range, {"t": [0.01], "medium": "air"}),
        S("to_local", sm.to_local, {"lat": [48.0], "lon": [11.0], "origin": (48.0, 11.0)}),
        S("GpsParams", sm.GpsParams, {"sigma": 2.0, "z_outlier": 0.05}),
        S("CompassParams", sm.CompassParams, {"kappa": 400.0, "z_outlier": 0.05}),
        S("IrParams", sm.IrParams, {"gain": 0.04, "sigma": 0.01}),
        S("BumperParams", sm.BumperParams, {"false_positive": 0.01, "false_negative": 0.05}),
        S("FeatureParams", sm.FeatureParams, {"min_points": 5, "split_distance": 0.05}),
        S("extract_features", sm.extract_features, {"scan": s, "params": sm.FeatureParams()}),
        S(
            "MapMatchingModel.correlation",
            sm.MapMatchingModel(g).correlation,
            {"local": local, "poses": POSES},
        ),
        S("LocalMap.cut", sm.LocalMap.cut, {"grid": g, "pose": [1.0, 1.0, 0.0], "size": 1.0}),
        S("build_map", sm.build_map, {"scans": log(), "resolution": 0.05, "clear_range": 4.0}),
        S("ScanLog.select", log().select, {"indices": [0, 2]}),
        S("ScanLog.scan", log().scan, {"index": 1}),
        S(
            "read_log",
            sm.read_log,
            {"path": str(ROOT / "data" / "carmen" / "intel-corrected.log.gz")},
        ),
        S(
            "OccupancyGrid.from_yaml",
            sm.OccupancyGrid.from_yaml,
            {"path": str(ROOT / "data" / "maps" / "lse_arena.yaml")},
        ),
    ]


def more_specimens() -> list[Specimen]:
    """The other sensors, the fits, files and the particle filter."""
    g, s, b, f = grid(), scan(), beam(), field_params()
    S = Specimen
    rng = np.random.default_rng(0)
    before = rng.normal(0, 1, (60, 3))
    motion = rng.normal(0, 0.1, (60, 3))
    after = sm.compose(before, motion)
    field = sm.LikelihoodFieldModel(g, f)
    odom = sm.OdometryMotionModel()
    folder = Path(tempfile.mkdtemp())
    caster = sm.RayCaster(g, "lut", max_range=5.0, theta_bins=16)
    caster_path = caster.save(folder / "caster.npz")

    def particle_filter(**settings: object) -> object:
        mcl = MonteCarloLocalization(g, field, odom, **settings)
        mcl.initialize([1.0, 1.0, 0.0], np.diag([0.01, 0.01, 0.01]))
        mcl.predict([0.01, 0.0, 0.0])
        mcl.update(s)
        return mcl.estimate()

    def filter_step(pose: object, covariance: object, motion: object, scan: object) -> object:
        mcl = MonteCarloLocalization(g, field, odom, 50, rng=1)
        mcl.initialize(pose, covariance)
        mcl.predict(motion)
        mcl.update(scan)
        return mcl.estimate()

    gps = sm.GpsModel(sm.GpsParams())
    compass = sm.CompassModel(sm.CompassParams())
    ir = sm.IrModel(g, sm.IrParams())
    bumper = sm.BumperModel(g, sm.Footprint.circular(), sm.BumperParams())
    match = sm.MapMatchingModel(g)
    local = sm.LocalMap.cut(g, [1.0, 1.0, 0.0], 1.0)
    return [
        S(
            "MonteCarloLocalization",
            particle_filter,
            {
                "n_particles": 50,
                "max_beams": 10,
                "tempering": 1.0,
                "resample_threshold": 0.5,
                "rng": 1,
            },
        ),
        S(
            "MonteCarloLocalization.initialize/predict/update",
            filter_step,
            {
                "pose": [1.0, 1.0, 0.0],
                "covariance": np.diag([0.01, 0.01, 0.01]),
                "motion": [0.01, 0.0, 0.0],
                "scan": s,
            },
        ),
        S(
            "GpsModel.log_likelihood",
            gps.log_likelihood,
            {"measurement": sm.GpsFix(1.0, 1.0), "poses": POSES},
        ),
        S(
            "GpsParams.fit",
            sm.GpsParams.fit,
            {"fixes": before[:, :2] + 0.5, "antenna": before[:, :2], "outlier_radius": 50.0},
        ),
        S(
            "CompassModel.log_likelihood",
            compass.log_likelihood,
            {"measurement": sm.CompassReading(0.3), "poses": POSES},
        ),
        S(
            "CompassParams.fit",
            sm.CompassParams.fit,
            {"phi": before[:, 2] + 0.01, "heading": before[:, 2]},
        ),
        S(
            "IrModel.log_likelihood",
            ir.log_likelihood,
            {
                "measurement": sm.IrScan(np.array([0.1]), np.array([[0.0, 0.0, 0.0]])),
                "poses": POSES,
            },
        ),
        S(
            "IrParams.fit",
            sm.IrParams.fit,
            {"intensity": 0.04 / np.linspace(0.1, 0.7, 50) ** 2, "d": np.linspace(0.1, 0.7, 50)},
        ),
        S(
            "BumperModel.log_likelihood",
            bumper.log_likelihood,
            {"measurement": sm.BumperReading(np.array([False, False])), "poses": POSES},
        ),
        S(
            "BumperParams.fit",
            sm.BumperParams.fit,
            {"pressed": np.array([True, False] * 20), "touching": np.array([True, False] * 20)},
        ),
        S(
            "Footprint.circular",
            sm.Footprint.circular,
            {"radius": 0.25, "margin": 0.01, "spacing": 0.005},
        ),
        S(
            "OdometryMotionModel.fit",
            sm.OdometryMotionModel.fit,
            {"before": before, "after": after, "motions": motion},
        ),
        S(
            "WheelEncoderModel.dead_reckoning",
            sm.WheelEncoderModel().dead_reckoning,
            {"ticks": [[100, 120]], "start": (0, 0, 0)},
        ),
        S(
            "LandmarkParams.fit",
            sm.LandmarkParams.fit,
            {
                "measurements": np.array([[2.2, 0.2, 0.0, 0.0], [1.4, 0.5, 0.0, 1.0]]),
                "poses": np.zeros((2, 3)),
                "landmarks": landmarks(),
            },
        ),
        S(
            "MapMatchingModel.log_likelihood",
            match.log_likelihood,
            {"measurement": local, "poses": POSES},
        ),
        S(
            "MapMatchingModel.global_search",
            match.global_search,
            {"local": local, "step": (0.2, 0.2, 0.5), "max_cells": 200},
        ),
        S(
            "LocalMap.from_scans",
            sm.LocalMap.from_scans,
            {"scans": log(), "poses": log().poses, "resolution": 0.05},
        ),
        S(
            "ScanLog",
            sm.ScanLog,
            {
                "ranges": np.ones((2, 3)),
                "angle_min": -0.1,
                "angle_increment": 0.1,
                "range_min": 0.0,
                "range_max": 5.0,
                "stamps": np.arange(2.0),
            },
        ),
        S(
            "SonarRing",
            sm.SonarRing,
            {"mounts": np.zeros((2, 3)), "opening": 0.3, "max_range": 5.0, "min_range": 0.0},
        ),
        S("SonarCone.echo", cone().echo, {"rays": POSES}),
        S(
            "SonarBeamParams",
            sm.SonarBeamParams,
            {"mixture": b, "opening": 0.3, "critical_angle": 0.5, "beyond": "lost"},
        ),
        S(
            "SonarLikelihoodFieldModel.log_likelihood",
            sm.SonarLikelihoodFieldModel(g, f).log_likelihood,
            {"measurement": sm.SonarScan(np.full(8, 1.0), ring()), "poses": POSES},
        ),
        S(
            "RingSimulator",
            sm.RingSimulator,
            {"grid": g, "ring": ring(), "mixture": b, "listening": 1.4},
        ),
        S("BeamParams.bind", b.bind, {"grid": g, "caster": "marching"}),
        S("LikelihoodFieldParams.bind", f.bind, {"grid": g, "unknown": "free", "off_map": "far"}),
        S("RayCaster.load", sm.RayCaster.load, {"path": str(caster_path), "grid": g}),
        S(
            "OccupancyGrid.to_yaml",
            g.to_yaml,
            {"path": str(folder / "map.yaml"), "mode": "trinary"},
        ),
        S("set_memory_limit", sm.set_memory_limit, {"limit": 1 << 32}),
    ]


def rest_specimens() -> list[Specimen]:
    """The remaining methods: densities and samplers, counts and the contract's hooks."""
    g, s, b, f = grid(), scan(), beam(), field_params()
    S = Specimen
    two = np.array([0.3, 0.6])
    field = sm.LikelihoodFieldModel(g, f)
    beam_model = sm.BeamModel(b, sm.RayCaster(g, max_range=5.0))
    sonar_scan = sm.SonarScan(np.full(8, 1.0), ring())
    sonar = sm.SonarBeamModel(sm.SonarBeamParams(b), cone())
    sonar_field = sm.SonarLikelihoodFieldModel(g, f)
    bumper = sm.BumperModel(g, sm.Footprint.circular(), sm.BumperParams())
    pressed = sm.BumperReading(np.array([False, False]))
    compass, heading = sm.CompassModel(sm.CompassParams()), sm.CompassReading(0.3)
    gps, fix = sm.GpsModel(sm.GpsParams()), sm.GpsFix(1.0, 1.0)
    ir = sm.IrModel(g, sm.IrParams())
    ir_scan = sm.IrScan(np.array([0.1]), np.array([[0.0, 0.0, 0.0]]))
    lm = sm.LandmarkModel(landmarks(), sm.LandmarkParams())
    features = np.array([[1.4, 0.5, 0.0, 0.0]])
    match = sm.MapMatchingModel(g)
    local = sm.LocalMap.cut(g, [1.0, 1.0, 0.0], 1.0)
    encoder = sm.WheelEncoderModel()
    ticks = np.array([[100.0, 120.0], [90.0, 80.0]])
    moved = sm.compose(POSES, encoder.odometry(ticks))
    sonar_poses = np.tile([1.0, 1.0, 0.0], (2, 1))
    hooks = [
        ("BumperModel", bumper, pressed),
        ("CompassModel", compass, heading),
        ("GpsModel", gps, fix),
        ("IrModel", ir, ir_scan),
        ("LandmarkModel", lm, features),
    ]
    counted = [
        *((name, model, m) for name, model, m in hooks),
        ("BeamModel", beam_model, s),
        ("LikelihoodFieldModel", field, s),
        ("SonarBeamModel", sonar, sonar_scan),
        ("SonarLikelihoodFieldModel", sonar_field, sonar_scan),
    ]
    return [
        *(
            S(f"{n}.counts", m.counts, {"measurement": z, "max_beams": 10, "poses": POSES})
            for n, m, z in counted
        ),
        S("MapMatchingModel.counts", match.counts, {"measurement": local, "poses": POSES}),
        *(S(f"{n}.parts", m.parts, {"measurement": z, "max_beams": 10}) for n, m, z in hooks),
        *(S(f"{n}.beams", m.beams, {"measurement": z, "max_beams": 10}) for n, m, z in counted[5:]),
        S("BeamParams.pdf", b.pdf, {"z": Z, "z_exp": Z}),
        S("BeamParams.components", b.components, {"z": Z, "z_exp": Z}),
        S(
            "BumperModel",
            sm.BumperModel,
            {"grid": g, "footprint": sm.Footprint.circular(), "params": sm.BumperParams()},
        ),
        S("BumperModel.touching", bumper.touching, {"poses": POSES, "sensor_pose": np.zeros(3)}),
        S(
            "BumperParams.logpdf",
            sm.BumperParams().logpdf,
            {"pressed": [True, False], "touching": [True, True]},
        ),
        S("BumperParams.sample", sm.BumperParams().sample, {"touching": [True, False], "rng": 1}),
        S("BumperReading", sm.BumperReading, {"pressed": np.array([True, False])}),
        S("CompassModel", sm.CompassModel, {"params": sm.CompassParams()}),
        S("CompassParams.logpdf", sm.CompassParams().logpdf, {"phi": two, "heading": two}),
        S("CompassParams.sample", sm.CompassParams().sample, {"heading": two, "rng": 1}),
        S("CompassReading", sm.CompassReading, {"heading": 0.3}),
        S("Footprint", sm.Footprint, {"segments": (np.array([[0.2, 0.0], [0.2, 0.1]]),)}),
        S("GpsFix", sm.GpsFix, {"east": 1.0, "north": 2.0}),
        S("GpsModel", sm.GpsModel, {"params": sm.GpsParams()}),
        S("GpsParams.logpdf", sm.GpsParams().logpdf, {"residual": [[0.5, 0.5]]}),
        S("GpsParams.sample", sm.GpsParams().sample, {"antenna": [[0.5, 0.5]], "rng": 1}),
        S("IrModel", sm.IrModel, {"grid": g, "params": sm.IrParams()}),
        S(
            "IrModel.expected_ranges",
            ir.expected_ranges,
            {"mounts": np.zeros((1, 3)), "poses": POSES, "sensor_pose": np.zeros(3)},
        ),
        S("IrParams.logpdf", sm.IrParams().logpdf, {"intensity": two, "d": two}),
        S("IrParams.sample", sm.IrParams().sample, {"d": two, "rng": 1}),
        S("IrParams.intensity", sm.IrParams().intensity, {"d": two}),
        S("IrParams.range_of", sm.IrParams().range_of, {"intensity": two}),
        S("IrScan", sm.IrScan, {"intensity": np.array([0.1]), "mounts": np.zeros((1, 3))}),
        S(
            "LandmarkFeatures",
            sm.LandmarkFeatures,
            {"values": features, "covariance": np.tile(np.eye(3), (1, 1, 1))},
        ),
        S(
            "LandmarkMap",
            sm.LandmarkMap,
            {"ids": np.arange(2), "xy": np.zeros((2, 2)), "signatures": np.zeros(2)},
        ),
        S("LandmarkMap.rows", landmarks().rows, {"ids": [1, 0]}),
        S(
            "LandmarkModel",
            sm.LandmarkModel,
            {"landmarks": landmarks(), "params": sm.LandmarkParams()},
        ),
        S("LandmarkModel.sample", lm.sample, {"poses": POSES, "rng": 1, "sensor_pose": (0, 0, 0)}),
        S("LandmarkParams.bind", sm.LandmarkParams().bind, {"landmarks": landmarks()}),
        S("LandmarkParams.expected_range", sm.LandmarkParams().expected_range, {"r_hat": two}),
        S(
            "LocalMap",
            sm.LocalMap,
            {"probability": np.full((4, 4), 0.5), "resolution": 0.05, "origin": (0.0, 0.0)},
        ),
        S("MapMatchingModel", sm.MapMatchingModel, {"grid": g, "params": sm.MapMatchingParams()}),
        S("MapMatchingParams", sm.MapMatchingParams, {"min_overlap": 0.5, "floor": 0.01}),
        S(
            "MapResult",
            sm.MapResult,
            {
                "grid": g,
                "log_odds": np.zeros((40, 40)),
                "hits": 1,
                "cleared": 0,
                "skipped": 0,
                "off_grid_updates": 0,
            },
        ),
        S(
            "OccupancyGrid.from_array",
            sm.OccupancyGrid.from_array,
            {"data": np.zeros((4, 4), np.int8), "resolution": 0.1, "origin": (0, 0, 0)},
        ),
        S(
            "OdometryMotionModel.propagate",
            sm.OdometryMotionModel().propagate,
            {"poses": POSES, "u": [0.1, 0.0, 0.0], "rng": 1},
        ),
        S(
            "RayCaster.save",
            sm.RayCaster(g, "lut", max_range=5.0, theta_bins=8).save,
            {"path": str(Path(tempfile.mkdtemp()) / "t.npz")},
        ),
        S(
            "RingSimulator.scan_time",
            sm.RingSimulator(g, ring()).scan_time,
            {"schedule": "sequential"},
        ),
        S(
            "ScanFeatures",
            sm.ScanFeatures,
            {
                "lines": np.zeros((0, 13)),
                "corners": np.zeros((0, 5)),
                "doors": np.zeros((0, 5)),
                "points": 0,
            },
        ),
        S(
            "SonarBeamModel",
            sm.SonarBeamModel,
            {"params": sm.SonarBeamParams(b), "cone": cone(), "density": "exact"},
        ),
        S("SonarBeamParams.bind", sm.SonarBeamParams(b).bind, {"grid": g, "theta_bins": 8}),
        S("SonarBeamParams.cone", sm.SonarBeamParams(b).cone, {"grid": g, "theta_bins": 8}),
        S(
            "SonarBeamParams.fit",
            sm.SonarBeamParams.fit,
            {"scans": [sonar_scan] * 2, "poses": sonar_poses, "grid": g, "opening": 0.3},
        ),
        S("SonarCone.surfaces", cone().surfaces, {"rays": POSES}),
        S(
            "SonarLikelihoodFieldModel",
            sm.SonarLikelihoodFieldModel,
            {"grid": g, "params": f, "unknown": "free", "off_map": "far"},
        ),
        S(
            "VelocityMotionModel.controls",
            sm.VelocityMotionModel.controls,
            {"before": POSES, "after": POSES + 0.01, "dt": 0.1},
        ),
        S(
            "VelocityMotionModel.propagate",
            sm.VelocityMotionModel().propagate,
            {"poses": POSES, "u": [0.5, 0.1, 0.1], "rng": 1},
        ),
        S("WheelEncoderModel.fit", encoder.fit, {"before": POSES, "after": moved, "ticks": ticks}),
        S(
            "WheelEncoderModel.logpdf",
            encoder.logpdf,
            {"before": POSES, "after": moved, "u": ticks},
        ),
        S(
            "WheelEncoderModel.propagate",
            encoder.propagate,
            {"poses": POSES, "u": [100.0, 120.0], "rng": 1},
        ),
        S("WheelEncoderModel.slips", encoder.slips, {"before": POSES, "after": moved, "u": ticks}),
        S("WheelEncoderModel.travel", encoder.travel, {"ticks": ticks}),
    ]


def public_callables() -> list[str]:
    """Every public function, constructor and method of the package that takes an argument,
    as the specimens name them, less :data:`EXEMPT`'s."""
    names = []
    for name in sm.__all__:
        obj = getattr(sm, name)
        if not inspect.isclass(obj):
            names += [name] if _takes_arguments(obj) else []
            continue
        if issubclass(obj, BaseException | enum.Enum) or name == "SensorModel":
            continue  # errors, enumerations and the contract's Protocol
        names += [name] if _takes_arguments(obj) else []
        for method, f in inspect.getmembers(obj, callable):
            ours = getattr(f, "__module__", "") or ""
            if method.startswith("_") or inspect.isclass(f) or not ours.startswith("sensormodels"):
                continue
            if method != "log_parts" and _takes_arguments(f):
                names.append(f"{name}.{method}")
    return names


def _takes_arguments(f: Callable[..., object]) -> bool:
    return any(p not in ("self", "cls") for p in inspect.signature(f).parameters)


def fleet_specimens() -> list[Specimen]:
    """The fleet's fit (in this process; the embedded log, one iteration) and its log list."""
    from sensormodels import fleet

    log = str(ROOT / "data" / "carmen" / "intel-corrected.log.gz")
    args = {
        "logs": [log],
        "maps": None,
        "client": None,
        "group_by": "pooled",
        "model": "likelihood_field",
        "references": None,
        "on_error": "fail",
        "checkpoint": None,
        "progress": None,
        "chunk_readings": 40_960,
        "max_iterations": 1,
        "tolerance": 1e-9,
        "topic": None,
        "start": None,
    }
    lists = {"logs": [log], "maps": None, "references": None, "group_by": "log"}
    return [
        Specimen("fleet.fit", fleet.fit, args),
        Specimen("fleet.fleet_logs", fleet.fleet_logs, lists),
    ]


def range_law_specimens() -> list[Specimen]:
    """The range law's and the incidence model's callables, and the log's velocity controls."""
    S, b, g = Specimen, beam(), grid()
    edges = (0.0, 0.5, np.pi / 2)
    incidence = sm.IncidenceParams(edges, (b, b), b)
    model = incidence.bind(g)
    field = sm.LikelihoodFieldModel(g, field_params())
    angles = np.tile(Z, 50)
    return [
        S("BeamParams.sigma", b.sigma, {"z_exp": Z}),
        S("IncidenceParams", sm.IncidenceParams, {"edges": edges, "bins": (b, b), "unresolved": b}),
        S("IncidenceParams.bin_of", incidence.bin_of, {"incidence": Z}),
        S("IncidenceParams.logpdf", incidence.logpdf, {"z": Z, "z_exp": Z, "incidence": Z}),
        S(
            "IncidenceParams.fit",
            sm.IncidenceParams.fit,
            {
                "z": angles,
                "z_exp": angles,
                "incidence": angles / 4,
                "max_range": 5.0,
                "edges": edges,
                "sigma_law": "linear",
                "min_beams": 20,
            },
        ),
        S("IncidenceParams.bind", incidence.bind, {"grid": g, "caster": "marching"}),
        S(
            "IncidenceBeamModel",
            sm.IncidenceBeamModel,
            {"params": incidence, "caster": model.caster},
        ),
        S(
            "IncidenceBeamModel.log_likelihood",
            model.log_likelihood,
            {"measurement": scan(), "poses": POSES, "max_beams": 10, "tempering": 1.0},
        ),
        S("IncidenceBeamModel.counts", model.counts, {"measurement": scan(), "poses": POSES}),
        S("IncidenceBeamModel.beams", model.beams, {"measurement": scan(), "max_beams": 10}),
        S("LikelihoodFieldModel.require_constant", field.require_constant, {"what": "x"}),
        S("ScanLog.velocity_controls", velocity_log().velocity_controls, {"max_dt": 1.0}),
    ]


@cache
def velocity_log() -> sm.ScanLog:
    return dataclasses.replace(log(), velocities=np.tile([0.2, 0.1], (len(log()), 1)))


def all_specimens() -> list[Specimen]:
    return [
        *specimens(),
        *more_specimens(),
        *rest_specimens(),
        *fleet_specimens(),
        *range_law_specimens(),
    ]


class _Timeout(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Timeout


def answer(call: Callable[[], object]) -> str:
    """The cell for one call."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(SECONDS)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            call()
        return "W" if caught else "·"
    except sm.SensorModelsError:
        return "E"
    except FileNotFoundError:
        return "F"
    except _Timeout:
        return "T"
    except Exception as exc:
        return f"✗ {type(exc).__name__}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def sweep(specimen: Specimen) -> list[tuple[str, list[str]]]:
    """Rows (argument, cells) of one callable; raises if the valid call itself fails. Runs in
    a temporary folder: a path argument of 'x' writes there."""
    with tempfile.TemporaryDirectory() as folder, contextlib.chdir(folder):
        return _sweep(specimen)


def _sweep(specimen: Specimen) -> list[tuple[str, list[str]]]:
    specimen.call(**specimen.args)
    rows = []
    for name in specimen.args:
        cells = []
        for _, value in BAD:
            args = {**specimen.args, name: value}
            cells.append(answer(lambda a=args: specimen.call(**a)))
        rows.append((name, cells))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address-space", type=float, default=4.0, help="GiB; 0: no limit")
    gib = parser.parse_args().address_space
    if gib > 0:
        limit = int(gib * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    header = " | ".join(label for label, _ in BAD)
    table = [f"| callable | argument | {header} |", "|---|---|" + "---|" * len(BAD)]
    findings = calls = callables = 0
    for specimen in all_specimens():
        callables += 1
        for name, cells in sweep(specimen):
            calls += len(cells)
            findings += sum(c not in ("E", "F", "·") for c in cells)
            table.append(f"| `{specimen.name}` | {name} | {' | '.join(cells)} |")
            print(table[-1], flush=True)
    lines = [
        "# Bad arguments: every public callable, each argument, twelve bad values",
        "",
        f"`python docs/bad_arguments.py` (under a {gib:g} GiB address-space limit). "
        f"{callables} callables, {calls} calls; findings: **{findings}**. `E`: the project's "
        "error naming the argument; `F`: FileNotFoundError naming the file (an OSError, as "
        "documented for a missing file); `·`: a result (the value means something there: a "
        "negative angle, `rng=None`, an empty batch); `✗`: another exception; `W`: a result "
        "with a warning; `T`: over 20 s. The commands and the malformed files are in "
        "[bad_inputs.md](bad_inputs.md). Left out: "
        + "; ".join(f"{k} ({why})" for k, why in EXEMPT.items())
        + ".",
        "",
        *table,
    ]
    (ROOT / "docs" / "bad_arguments.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
