"""The readers under mutated input: the smoke run of docs/fuzz.py, and the cases it found."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import sensormodels as sm
from sensormodels.io.amcl import read_amcl
from sensormodels.io.map_server import read_map
from sensormodels.io.sonar import read_udacity8

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs"))
import fuzz


@pytest.fixture(scope="module")
def targets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    return folder, fuzz.targets(folder)


def test_every_seed_reads(targets):
    # A seed that fails to read would make every mutant an error and test nothing.
    folder, found = targets
    for target in found:
        path = folder / f"seed{target.suffix}"
        path.write_bytes(target.seed)
        target.read(path)


def test_mutants_end_in_a_result_or_the_projects_errors(targets):
    folder, found = targets
    for k, target in enumerate(found):
        outcome = fuzz.fuzz(target, 150, seed=1000 + k, folder=folder)
        assert outcome.findings == [], (target.name, outcome.findings[:3])
        assert outcome.executions == 150
        # Mutants reach past the first check: some read (the text formats), some are refused.
        assert sum(outcome.errors.values()) > 0, target.name


def test_mutations_change_the_seed_and_are_reproducible():
    seed = b"ODOM 1.0 2.0 0.5\n" * 20
    a = [fuzz.mutate(seed, np.random.default_rng(3), True) for _ in range(3)]
    b = [fuzz.mutate(seed, np.random.default_rng(3), True) for _ in range(3)]
    assert a == b and all(m != seed for m in a[:1])


# --- what the fuzzing found (each raised a bare TypeError, AttributeError or UnicodeDecodeError)


def test_a_map_origin_beyond_numpy_integers_reads_or_is_a_format_error(tmp_path):
    # 10**30 (beyond int64: numpy's isfinite raised TypeError on it) is a number; 10**400 is
    # beyond a float.
    (tmp_path / "m.pgm").write_bytes(b"P5 2 2 255\n" + bytes([0, 255, 255, 0]))

    def map_with(origin: str, resolution: str = "0.05") -> Path:
        (tmp_path / "m.yaml").write_text(
            f"image: m.pgm\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        return tmp_path / "m.yaml"

    assert read_map(map_with(f"[{10**30}, 0, 0]")).origin[0] == 1e30
    with pytest.raises(sm.FileFormatError, match="origin"):
        read_map(map_with(f"[{10**400}, 0, 0]"))
    with pytest.raises(sm.FileFormatError, match="resolution"):
        read_map(map_with("[0, 0, 0]", str(10**400)))


def test_an_amcl_key_that_is_not_a_mapping_is_a_format_error(tmp_path):
    path = tmp_path / "amcl.yaml"
    path.write_text("amcl: just text\n")
    with pytest.raises(sm.FileFormatError, match="mapping"):
        read_amcl(path, 30.0)
    path.write_text("laser_model_type: {beam: 1}\n")  # unhashable: a TypeError before
    with pytest.raises(sm.FileFormatError, match="laser_model_type"):
        read_amcl(path, 30.0)


def test_a_sonar_table_that_is_not_text_is_a_format_error(tmp_path):
    measurements, poses = tmp_path / "m.txt", tmp_path / "p.txt"
    measurements.write_bytes(b"1 2 3 4 5 6 7 8 9\n\xb6\xff\n")
    poses.write_text("1 0 0 0\n")
    with pytest.raises(sm.FileFormatError, match="not a text table"):
        read_udacity8(measurements, poses)
