"""Shared helpers for the tests."""

from __future__ import annotations

import os
from typing import Any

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


def difference(a: Any, b: Any, path: str = "") -> str | None:
    """Where ``a`` and ``b`` first differ, or None if they are the same exactly: of the same
    type (a float32 is not a float64, a tuple not a list); dicts with the same keys in the
    same order and the same values, lists and tuples element by element, numpy arrays of the
    same dtype and shape and ``np.array_equal`` (NaN equal to NaN), floats (numpy's too) by
    ``==`` (NaN equal to NaN), anything else by ``==``. One ulp is a difference."""
    where = path or "the value"
    if type(a) is not type(b):
        return f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        if list(a) != list(b):
            return f"{where}: keys {list(a)} vs {list(b)}"
        items = [(a[k], b[k], f"{path}[{k!r}]") for k in a]
    elif isinstance(a, list | tuple):
        if len(a) != len(b):
            return f"{where}: length {len(a)} vs {len(b)}"
        items = [(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b, strict=True))]
    elif isinstance(a, np.ndarray):
        if a.dtype != b.dtype or a.shape != b.shape:
            return f"{where}: {a.dtype} {a.shape} vs {b.dtype} {b.shape}"
        nan = a.dtype.kind in "fc"
        if np.array_equal(a, b, equal_nan=nan):
            return None
        differ = (a != b) & ~(np.isnan(a) & np.isnan(b)) if nan else a != b
        k = tuple(int(i) for i in np.argwhere(differ)[0])
        return f"{where}{list(k)}: {a[k]!r} vs {b[k]!r}"
    elif isinstance(a, float | np.floating):
        same = a == b or (a != a and b != b)
        return None if same else f"{where}: {a!r} vs {b!r}"
    else:
        return None if a == b else f"{where}: {a!r} vs {b!r}"
    for x, y, at in items:
        found = difference(x, y, at)
        if found is not None:
            return found
    return None


def same(a: Any, b: Any) -> bool:
    """``a`` and ``b`` are the same exactly (``difference``)."""
    return difference(a, b) is None


def assert_same(a: Any, b: Any) -> None:
    """Fail, saying where, unless ``a`` and ``b`` are the same exactly (``difference``)."""
    found = difference(a, b)
    assert found is None, found


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
