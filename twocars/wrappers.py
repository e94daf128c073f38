"""Wrappers: a discrete steering set for tabular and DQN users; games from a list of starts;
actions as corrections to a fixed law (residual policies)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper, BaseWrapper

from twocars.starts import Start


def steering_levels(n: int) -> np.ndarray:
    """``n`` evenly spaced steering values over [-1, 1] (n >= 2), float32."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ValueError(f"the number of steering levels must be an integer >= 2, got {n!r}")
    return np.linspace(-1.0, 1.0, n, dtype=np.float32)


def _level(levels: np.ndarray, action: Any, who: str) -> np.ndarray:
    try:
        k = int(action)
    except (TypeError, ValueError):
        raise ValueError(f"discrete action for {who} must be an integer, got {action!r}") from None
    if k != action or not 0 <= k < len(levels):
        raise ValueError(
            f"discrete action for {who} must be in 0..{len(levels) - 1}, got {action!r}"
        )
    return levels[k : k + 1].copy()


class DiscreteSteering(gym.ActionWrapper):
    """``Discrete(n)`` actions: action k steers ``levels[k]``. Wraps a Gymnasium view; given
    a PettingZoo parallel env it returns ``DiscreteSteeringParallel``, given an AEC env
    ``DiscreteSteeringAEC``."""

    def __new__(cls, env: Any, n: int = 5) -> Any:
        if isinstance(env, ParallelEnv):
            return DiscreteSteeringParallel(env, n)
        if isinstance(env, AECEnv):
            return DiscreteSteeringAEC(env, n)
        if not isinstance(env, gym.Env):
            raise TypeError(
                f"DiscreteSteering wraps a Gymnasium env or a PettingZoo env, got {type(env)}"
            )
        return super().__new__(cls)

    def __init__(self, env: gym.Env, n: int = 5) -> None:
        super().__init__(env)
        self.levels = steering_levels(n)
        self.action_space = spaces.Discrete(n)

    def action(self, action: Any) -> np.ndarray:
        return _level(self.levels, action, "the learner")


class _DiscreteSpaces:
    """``Discrete(n)`` action spaces for every agent of a PettingZoo env."""

    levels: np.ndarray
    _spaces: dict[str, spaces.Discrete]

    def _discrete(self, agents: list[str], n: int) -> None:
        self.levels = steering_levels(n)
        self._spaces = {a: spaces.Discrete(n) for a in agents}

    def action_space(self, agent: str) -> spaces.Discrete:
        if agent not in self._spaces:
            raise ValueError(f"unknown agent {agent!r}; agents are {list(self._spaces)}")
        return self._spaces[agent]


class DiscreteSteeringParallel(_DiscreteSpaces, BaseParallelWrapper):
    """The parallel env with ``Discrete(n)`` actions for every agent."""

    def __init__(self, env: Any, n: int = 5) -> None:
        super().__init__(env)
        self._discrete(env.possible_agents, n)

    def step(self, actions: dict[str, Any]) -> Any:
        return self.env.step({a: _level(self.levels, k, repr(a)) for a, k in actions.items()})


class DiscreteSteeringAEC(_DiscreteSpaces, BaseWrapper):
    """The AEC env with ``Discrete(n)`` actions for every agent (``None`` for a dead step)."""

    def __init__(self, env: Any, n: int = 5) -> None:
        super().__init__(env)
        self._discrete(env.possible_agents, n)

    def step(self, action: Any) -> None:
        who = repr(self.env.agent_selection)
        self.env.step(None if action is None else _level(self.levels, action, who))


class CycleStarts(gym.Wrapper):
    """Resets to the next of a list of starts (then the env's own sampler once used up)."""

    def __init__(self, env: gym.Env, starts: Sequence[Start]) -> None:
        super().__init__(env)
        self.starts, self._next = list(starts), 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if self._next < len(self.starts) and not (options and "initial_state" in options):
            options = {**(options or {}), "initial_state": self.starts[self._next]}
            self._next += 1
        return self.env.reset(seed=seed, options=options)


class Corrections(gym.Wrapper):
    """Actions as corrections to a fixed law: the car steers ``clip(base(obs) + action, -1,
    1)``, ``obs`` the last observation the wrapped Gymnasium view returned (unscaled: wrap
    before any observation scaling). A residual policy learns through it; its zero action
    is the law itself (``baselines.ppo_residual``; ``twocars.sb3.BatchedVecEnv(base=...)``
    on batched arenas)."""

    def __init__(self, env: gym.Env, base: Any) -> None:
        if not callable(base):
            raise TypeError(f"base must be a steering law obs -> float, got {base!r}")
        super().__init__(env)
        self.base = base
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> Any:
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action: Any) -> Any:
        if self._obs is None:
            raise RuntimeError("Corrections.step before reset")
        steer = np.clip(float(self.base(self._obs)) + np.asarray(action, np.float64), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(steer.astype(np.float32))
        self._obs = obs
        return obs, reward, terminated, truncated, info
