"""Shared helpers for the tests."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def steer(value: float) -> np.ndarray:
    """A steering action."""
    return np.array([value], dtype=np.float32)


def play(env, policies, options=None, seed=None, max_steps=10_000):
    """Play one game with ``policies[agent](obs) -> float``; returns (steps, last infos,
    every step's infos merged per agent)."""
    obs, infos = env.reset(seed=seed, options=options)
    final = {a: dict(i) for a, i in infos.items()}
    steps = 0
    while env.agents and steps < max_steps:
        obs, _, _, _, infos = env.step({a: steer(policies[a](obs[a])) for a in env.agents})
        for a, i in infos.items():
            final[a] = i
        steps += 1
    return steps, final


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
