"""The client recipes of ``docs/examples/`` run, for a few iterations, on 1v1 and 3v2, with
the env unchanged; each is skipped (saying what to install) when its library is missing.

CI installs SB3, SuperSuit and RLlib (the test extra); TorchRL, BenchMARL, Tianshou and
AgileRL each run in a venv of their own, e.g. for Tianshou::

    python -m venv /tmp/ts && /tmp/ts/bin/pip install "torch==2.13.0" "tianshou==2.1.*" -e . pytest
    /tmp/ts/bin/python -m pytest tests/test_examples.py
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "docs" / "examples"

# (script, the modules it needs, what to install, its short-run arguments)
RECIPES = [
    ("sb3_make_vec", ["stable_baselines3"], "stable-baselines3", ["--timesteps", "1024"]),
    ("supersuit_sb3", ["supersuit", "stable_baselines3"], "supersuit stable-baselines3",
     ["--timesteps", "1024"]),
    ("rllib_ppo", ["ray.rllib", "tree"], "'twocars[rllib]'", ["--iterations", "1", "--batch", "256"]),
    ("torchrl_ippo", ["torchrl"], "torchrl", ["--iterations", "1", "--frames", "200"]),
    ("benchmarl_ippo", ["benchmarl"], "benchmarl", ["--iterations", "1", "--frames", "200"]),
    ("tianshou_dqn", ["tianshou"], "tianshou", ["--iterations", "1", "--epoch-steps", "200"]),
    ("agilerl_matd3", ["agilerl"], "agilerl", ["--iterations", "40"]),
]  # fmt: skip


def _missing(modules: list[str]) -> str | None:
    for name in modules:
        try:
            if importlib.util.find_spec(name) is None:
                return name
        except (ImportError, ValueError):  # a parent package is missing
            return name
    return None


@pytest.mark.parametrize("players", ["1v1", "3v2"])
@pytest.mark.parametrize(
    ("script", "modules", "install", "args"), RECIPES, ids=[r[0] for r in RECIPES]
)
def test_recipe_runs(script, modules, install, args, players):
    missing = _missing(modules)
    if missing is not None:
        pytest.skip(f"{script} needs {missing}: pip install {install}")
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "PYTHONPATH": str(ROOT)}
    command = [sys.executable, str(EXAMPLES / f"{script}.py"), "--players", players, *args]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    last = done.stdout.strip().splitlines()[-1]
    assert last.startswith(f"{script} {players}"), last
    assert "playing=" not in last  # games are tallied by how they ended
