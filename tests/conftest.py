"""Shared fixtures: the embedded data and, where present, the larger shared collection."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
SHARED = REPO.parent / "shared" / "data"


def shared(*parts: str) -> Path:
    """A file of ../shared/data, or skip the test when the collection is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not present (the shared data collection is optional)")
    return path


@pytest.fixture(scope="session")
def intel_log():
    import sensormodels as sm

    return sm.read_log(DATA / "carmen" / "intel-corrected.log.gz")
