"""Shared fixtures: the embedded data and, where present, the larger shared collection."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests on a fixed sequence of examples, so that a submission's verdict does
# not depend on the draw; local runs keep exploring new examples.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
SHARED = REPO.parent / "shared" / "data"


def shared(*parts: str) -> Path:
    """A file of ../shared/data, or skip the test when the collection is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not present (the shared data collection is optional)")
    return path


def real(*parts: str) -> Path:
    """A real data file: the embedded copy in data/ where there is one, else :func:`shared`."""
    embedded = DATA.joinpath(*parts)
    return embedded if embedded.exists() else shared(*parts)


@pytest.fixture(scope="session")
def intel_log():
    import sensormodels as sm

    return sm.read_log(DATA / "carmen" / "intel-corrected.log.gz")


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """``sensormodels demo`` run once for the session: its output directory and what it printed."""
    import contextlib
    import io

    from sensormodels.cli import main

    out = tmp_path_factory.mktemp("demo")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["demo", "--out", str(out), "--data", str(DATA)]) == 0
    return out, printed.getvalue()
