"""The README's usage example runs, and CI runs the README's test command."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_usage_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks, "the README has a python example"
    exec(compile(blocks[0], "README.md", "exec"), {})
    assert capsys.readouterr().out.startswith("captured")


def test_plug_in_example_runs(capsys):
    block = re.findall(r"```python\n(.*?)```", README, flags=re.S)[1]
    assert len(block.strip().splitlines()) <= 30  # "about 20 lines"
    exec(compile(block, "README.md", "exec"), {})
    rate = float(capsys.readouterr().out.strip())
    assert 0.0 <= rate <= 1.0


def test_observation_tables_are_the_one_table():
    """The README's and the env docstring's observation tables are generated from
    ``twocars.observation.TABLE`` (regenerate with ``markdown_table()``)."""
    import twocars
    from twocars.observation import NAMES, markdown_table

    table = markdown_table()
    assert table in README, "README.md's observation table is stale: paste markdown_table()"
    doc = "\n".join(line.strip() for line in (twocars.PursuitEvasionEnv.__doc__ or "").splitlines())
    assert table in doc
    assert len(table.splitlines()) == 2 + len(NAMES)


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)
    assert "benchmarks.run" in commands[0]
    assert "pytest" in commands[1]
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


def test_lint_is_clean():
    import shutil
    import subprocess

    ruff = shutil.which("ruff")
    if ruff is None:  # pragma: no cover - ruff is in the test extra
        raise AssertionError("ruff is part of the test extra: pip install -e '.[test]'")
    for args in (["check", "."], ["format", "--check", "."]):
        out = subprocess.run([ruff, *args], cwd=ROOT, capture_output=True, text=True)
        assert out.returncode == 0, out.stdout + out.stderr


def test_types_are_clean():
    """mypy, configured in pyproject.toml ([tool.mypy]: the four packages), reports nothing."""
    import importlib.util
    import subprocess
    import sys

    import pytest

    if importlib.util.find_spec("mypy") is None:  # pragma: no cover - mypy is in the test extra
        pytest.skip("mypy is part of the test extra: pip install -e '.[test]'")
    out = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
