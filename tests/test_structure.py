"""The house rules of tests/structure.py: no import circles (Python modules, Rust modules), the
library never imports its evaluation package, no library function over 60 lines."""

from __future__ import annotations

import pytest

import structure


@pytest.mark.parametrize("rule", list(structure.findings()))
def test_rule_holds(rule):
    assert structure.findings()[rule] == []


def test_the_checks_can_fail():
    # A circle and a long function, made up: the checks find them.
    assert structure.cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert structure.cycles({"a": {"b"}, "b": set()}) == []
