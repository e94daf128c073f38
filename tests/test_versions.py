"""The declared lower bounds are the versions CI tests the API on (``.ci/lowest``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent


def _lower_bound(requirement: Requirement) -> Version:
    lows = [Version(s.version) for s in requirement.specifier if s.operator == ">="]
    assert len(lows) == 1, f"{requirement} needs one lower bound (>=)"
    return lows[0]


def _pins() -> dict[str, Version]:
    pins = {}
    for line in (ROOT / ".ci" / "lowest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = Version(version)
    return pins


def test_the_lowest_pins_are_the_declared_lower_bounds():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = [Requirement(r) for r in project["dependencies"]]
    declared += [Requirement(r) for r in project["optional-dependencies"]["render"]]
    bounds = {r.name.lower(): _lower_bound(r) for r in declared}
    assert _pins() == bounds
    for requirement in declared:  # the pins are allowed (upper bounds included)
        assert requirement.specifier.contains(bounds[requirement.name.lower()])


def test_ci_runs_the_api_tests_on_the_lowest_versions():
    run = (ROOT / ".ci" / "run").read_text()
    lowest = (ROOT / ".ci" / "lowest").read_text()
    assert "bash .ci/lowest" in run
    assert "-r .ci/lowest.txt" in lowest and "tests/test_api.py" in lowest
    assert "torch" not in _pins()  # the API tests need no torch
