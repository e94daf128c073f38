"""Ready steering laws for cars that no learner drives, acting on one agent's observation.

Each returns the steering delta in [-1, 1] as a float. Angles in the observation are "own
heading minus the bearing of X" (> 0: X is to the right), so turning toward X means steering
by the negative of that angle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from twocars import fused
from twocars.config import GameConfig
from twocars.dubins import best_cs_inside, best_cs_inside_batch
from twocars.fused import dubins as fused_dubins
from twocars.fused import seek as fused_seek
from twocars.observation import index, wrap

Policy = Callable[[np.ndarray], float]
_X, _Y, _HEADING = (int(i) for i in index("x", "y", "heading"))


def turn_toward(angle_error: float, turn_rate: float, dt: float) -> float:
    """Turn to cancel ``angle_error`` (heading minus desired bearing) at the maximum rate
    without overshoot: delta = clip(-error / (w_max dt), -1, 1)."""
    delta = -angle_error / (turn_rate * dt)
    return -1.0 if delta < -1.0 else 1.0 if delta > 1.0 else delta


@dataclass(frozen=True)
class SteerToward:
    """Turn so that the observation angle ``entry`` (minus ``offset``) goes to zero."""

    entry: str
    turn_rate: float
    dt: float
    offset: float = 0.0
    _i: int = field(init=False, repr=False, compare=False)  # the entry's index

    def __post_init__(self) -> None:
        object.__setattr__(self, "_i", int(index(self.entry)[0]))

    def __call__(self, obs: np.ndarray) -> float:
        error = float(obs[self._i])
        if self.offset:
            error = wrap(error - self.offset)
        return turn_toward(error, self.turn_rate, self.dt)

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """The steering for many observations at once (rows)."""
        error = obs[:, self._i].astype(np.float64)
        if self.offset:
            error = wrap(error - self.offset)
        return np.clip(-error / (self.turn_rate * self.dt), -1.0, 1.0)


@dataclass(frozen=True)
class SeekPoint:
    """Drive to a fixed point along the shorter Dubins CS path (``twocars.dubins``) that
    stays inside the arena: a full turn, then straight, without overshooting the tangent."""

    point: tuple[float, float]
    turn_rate: float
    speed: float
    dt: float
    arena: tuple[float, float, float, float]

    def __call__(self, obs: np.ndarray) -> float:
        x, y, th = float(obs[_X]), float(obs[_Y]), float(obs[_HEADING])
        radius = self.speed / self.turn_rate
        _, sigma, alpha, _ = best_cs_inside(x, y, th, radius, *self.point, self.arena)
        step = self.turn_rate * self.dt
        if alpha < 1e-6:  # on the tangent up to rounding: straight on
            return 0.0
        return float(sigma) if alpha >= step else sigma * alpha / step

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """The steering for many observations at once (rows): with numba, settled where it
        can be without libm (``twocars.fused.seek``: the same steering), the rest by the
        exact paths in one call (``twocars.fused.dubins.exact_steering``)."""
        x, y, th = (obs[:, k].astype(np.float64) for k in (_X, _Y, _HEADING))
        if not fused.ENABLED:
            return self._exact(x, y, th, self.speed / self.turn_rate, self.turn_rate * self.dt)
        return self._settled(x, y, th, np.ones(len(x), dtype=np.bool_))

    def batch_alive(self, obs: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """``batch`` of the rows whose car is ``alive`` (1-d bool), 0 for the others: with
        numba, read from ``obs`` where it lies (a strided column of the game's observations
        is fine), with no rows copied out (``steer_many`` calls this)."""
        if not fused.ENABLED:
            out = np.zeros(len(obs))
            rows = np.flatnonzero(alive)
            if len(rows):
                out[rows] = self.batch(obs[rows])
            return out
        xyt, playing = np.empty((3, len(obs))), np.empty(len(obs), dtype=np.bool_)
        fused_seek.gather(obs, alive, _X, _Y, _HEADING, xyt, playing)
        return self._settled(xyt[0], xyt[1], xyt[2], playing)

    def _settled(
        self, x: np.ndarray, y: np.ndarray, th: np.ndarray, alive: np.ndarray
    ) -> np.ndarray:
        """With numba: settled without libm where it can be (``twocars.fused.seek``), the
        rest by the exact paths in one call; 0 where not ``alive``."""
        radius, step, rect = self.speed / self.turn_rate, self.turn_rate * self.dt, self._rect
        out = np.empty(len(x))
        rows = fused_seek.steer(x, y, th, alive, radius, *self.point, rect, step, out)
        if len(rows):
            fused_dubins.exact_steering(x, y, th, rows, radius, *self.point, rect, step, out)
        return out

    @cached_property
    def _rect(self) -> np.ndarray:
        """The arena as the kernels take it (made once)."""
        return np.array(self.arena, dtype=np.float64)

    def _exact(
        self, x: np.ndarray, y: np.ndarray, th: np.ndarray, radius: float, step: float
    ) -> np.ndarray:
        """The steering by the exact paths (1-d float64 arrays): compiled with libm's
        functions (``twocars.fused.dubins.exact_steering``) where numba is, else numpy's."""
        if fused.ENABLED:
            x, y, th = (np.ascontiguousarray(v, dtype=np.float64) for v in (x, y, th))
            out = np.empty(len(x))
            rows = np.arange(len(x))
            fused_dubins.exact_steering(x, y, th, rows, radius, *self.point, self._rect, step, out)
            return out
        _, sigma, alpha, _ = best_cs_inside_batch(x, y, th, radius, *self.point, self.arena)
        return np.where(alpha < 1e-6, 0.0, sigma * np.minimum(alpha / step, 1.0))


def seek_target(config: GameConfig) -> Policy:
    """The paper's evader (Section 7): heads for the target at its maximum turn rate,
    disregarding the pursuer. PAPER_NOTES turns toward the target's bearing without
    overshoot; that orbits forever when the target lies inside the turning circle, so this
    law follows the shorter CS path instead, which is the same turn whenever the target is
    outside the circle on the side it turns to (as from the paper's test start), and
    it takes the other turn when the shorter one would leave the arena."""
    if config.target is None:
        raise ValueError("seek_target needs a target; this game has none (use flee)")
    return SeekPoint(
        config.target, config.evader_turn_rate, config.evader_speed, config.dt, config.arena
    )


def flee(config: GameConfig) -> Policy:
    """Evader for the classic game: turns to head straight away from its nearest pursuer."""
    return SteerToward("eps", config.evader_turn_rate, config.dt, offset=math.pi)


def pure_pursuit(config: GameConfig) -> Policy:
    """Pursuer that turns toward the evader's line of sight at its maximum rate."""
    return SteerToward("eps", config.pursuer_turn_rate, config.dt)


def default_evader(config: GameConfig) -> Policy:
    """The scripted evader: ``seek_target`` with a target, ``flee`` without."""
    return seek_target(config) if config.target is not None else flee(config)


def steer_many(
    policies: Any, obs: np.ndarray, alive: np.ndarray | None = None, steps: np.ndarray | None = None
) -> np.ndarray:
    """Steering of every car (of the ``alive`` mask) from per-car policies (a list, one per
    car): a policy's ``batch(rows)`` when it has one, else row by row; 0 for the others.
    ``steps``: each game's step count (the games along the first axis), for a policy that
    reads the game's clock, ``batch_clocked(rows' observations, rows, their steps)`` (a plan
    followed step by step: ``benchmarks.plan_follower``)."""
    out = np.zeros(obs.shape[:2])
    for i, policy in enumerate(policies):
        if alive is not None and steps is None and hasattr(policy, "batch_alive"):
            out[:, i] = policy.batch_alive(obs[:, i], alive[:, i])  # reads obs in place
            continue
        rows = np.arange(obs.shape[0]) if alive is None else np.flatnonzero(alive[:, i])
        if steps is not None and hasattr(policy, "batch_clocked"):
            if len(rows):
                out[rows, i] = policy.batch_clocked(obs[rows, i], rows, steps[rows])
            continue
        if hasattr(policy, "batch"):  # a law with an array version (twocars.policies)
            if len(rows) == obs.shape[0]:  # every game's car: a view, not a copy
                out[:, i] = policy.batch(obs[:, i])
            elif len(rows):
                out[rows, i] = policy.batch(obs[rows, i])
            continue
        for a in rows:
            out[a, i] = policy(obs[a, i])
    return out
