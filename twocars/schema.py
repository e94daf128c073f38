"""The shapes every client stacks: the info of a car and the game's global state."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from twocars.config import GameConfig
from twocars.observation import bounds, index
from twocars.outcomes import PLAYING
from twocars.starts import wrap_heading

_F32 = np.float32


def car_info(x: float, y: float, heading: float, time: float) -> dict[str, Any]:
    """The info of a car still playing (the schema every info has). Its ``point`` is its own
    position: not NaN, which PettingZoo's ``seed_test`` (``np.allclose``) and Tianshou's
    buffer (``MalformedBufferError``) both refuse."""
    pose = np.array((x, y, heading))
    return {"pose": pose, "outcome": PLAYING, "time": time, "point": pose[:2]}


def state_space(config: GameConfig) -> spaces.Box:
    low, high = bounds(config)
    x, y, heading = (int(k) for k in index("x", "y", "heading"))
    car_low = [low[x], low[y], -math.pi, 0.0]
    car_high = [high[x], high[y], math.pi, 1.0]
    n = len(config.agents)
    target = [] if config.target is None else list(config.target)
    return spaces.Box(
        np.array(car_low * n + target, dtype=_F32),
        np.array(car_high * n + target, dtype=_F32),
        dtype=_F32,
    )


def state_vector(arena: Any, target: tuple[float, float] | None) -> np.ndarray:
    """The game's global state (``state_space``): every car's (x, y, heading, alive) in agent
    order, then the target's (x, y) when the game has one; float32."""
    live = set(arena.live)
    values: list[float] = []
    for i in range(arena.n_cars):
        values += [arena.x[i], arena.y[i], wrap_heading(arena.heading[i]), float(i in live)]
    if target is not None:
        values += list(target)
    return np.array(values, dtype=_F32)
