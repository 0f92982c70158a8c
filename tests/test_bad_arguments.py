"""Every public callable, each argument replaced by each of twelve bad values
(docs/bad_arguments.py, whose table is docs/bad_arguments.md): the project's own error, a
FileNotFoundError naming a missing file, or a result where the value has a meaning; never
another exception, a warning or a hang."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs"))
import bad_arguments

SPECIMENS = bad_arguments.all_specimens()


@pytest.mark.parametrize("specimen", SPECIMENS, ids=[s.name for s in SPECIMENS])
def test_bad_arguments_get_the_projects_answers(specimen: bad_arguments.Specimen) -> None:
    labels = [label for label, _ in bad_arguments.BAD]
    findings = [
        (argument, labels[k], cell)
        for argument, cells in bad_arguments.sweep(specimen)
        for k, cell in enumerate(cells)
        if cell not in ("E", "F", "·")
    ]
    assert findings == []


def test_every_public_callable_is_swept() -> None:
    swept = {s.name for s in SPECIMENS}
    assert [name for name in bad_arguments.public_callables() if name not in swept] == []


def test_the_sweep_reports_a_finding() -> None:
    """The sweep itself can fail: a callable that lets a TypeError through is a finding."""

    def careless(x: float) -> float:
        return float(x) + 1

    rows = bad_arguments.sweep(bad_arguments.Specimen("careless", careless, {"x": 1.0}))
    cells = dict(zip([label for label, _ in bad_arguments.BAD], rows[0][1], strict=True))
    assert cells["None"] == "✗ TypeError" and cells["'x'"] == "✗ ValueError"
    assert cells["nan"] == "·"
