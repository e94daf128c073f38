"""Rewards: the paper's reinforcement block (Eqs 42-45) and the evader's own reward.

Pursuer, every step (Eq. 45, a one-rule fuzzy system, PAPER_NOTES section 2)::

    r(k+1) = min[ mu_closing(D_dot(k+1)), mu_near(D(k+1)) ]
    mu_closing(D_dot) = clip(D_dot / c, 0, 1),     c = V_e - V_p < 0  (closing at full speed)
    mu_near(D)        = clip((far - D) / (far - l), 0, 1)

``mu_closing`` is a triangle centred on the maximum approach speed c (Fig. 17) whose left
shoulder saturates (closing faster than c, head on, is as good) and which is 0 when the
distance does not shrink; ``mu_near`` is 1 at capture distance l and 0 at ``far`` (the arena
diagonal by default). So r is in [0, 1], high when the pursuer closes at full speed and is near.
If V_p <= V_e (a legal but unusual game) c is -V_p.

Evader, every step (this project's, documented in the env)::

    with a target:    0.5 * dD_pursuer / ((V_p + V_e) dt) + 0.5 * (-dD_target) / (V_e dt)
    without a target: dD_pursuer / ((V_p + V_e) dt)

(moving away from the nearest pursuer and toward the target), each term in [-1, 1].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twocars.config import GameConfig
from twocars.observation import index

_D, _T = (int(k) for k in index("distance", "target_distance"))


def closing_speed(config: GameConfig) -> float:
    """Centre c of the closing-speed set (Fig. 17): V_e - V_p, px/s (negative)."""
    if config.pursuer_speed > config.evader_speed:
        return config.evader_speed - config.pursuer_speed
    return -config.pursuer_speed


def reinforcement_far(config: GameConfig) -> float:
    """Distance at which mu_near reaches 0, px."""
    return config.diagonal if config.reward_far is None else config.reward_far


def reinforcement(
    distance: Any, distance_rate: Any, c: float, near: float, far: float, xp: Any = None
) -> Any:
    """Eq. 45 for floats (``xp=None``) or numpy arrays (``xp=numpy``)."""
    if xp is None:  # the env's hot path: plain float comparisons
        mu_closing = distance_rate / c
        mu_closing = 0.0 if mu_closing < 0.0 else 1.0 if mu_closing > 1.0 else mu_closing
        mu_near = (far - distance) / (far - near)
        mu_near = 0.0 if mu_near < 0.0 else 1.0 if mu_near > 1.0 else mu_near
        return mu_closing if mu_closing < mu_near else mu_near  # Eq. 45: min of the two sets
    mu_closing = xp.clip(distance_rate / c, 0.0, 1.0)
    mu_near = xp.clip((far - distance) / (far - near), 0.0, 1.0)
    return xp.minimum(mu_closing, mu_near)


def evader_progress(d_pursuer_change: Any, d_target_change: Any | None, config: GameConfig) -> Any:
    """The evader's step reward from the change of its distances (see module docstring)."""
    away = d_pursuer_change / ((config.pursuer_speed + config.evader_speed) * config.dt)
    if d_target_change is None:
        return away
    return 0.5 * away - 0.5 * d_target_change / (config.evader_speed * config.dt)


class ObservedReinforcement:
    """Eq. 45 computed by a learner from two successive observations (the distance D and
    D_dot = DeltaD / dt, Eqs 42-44): the reinforcement block of Algorithm 1."""

    def __init__(self, config: GameConfig) -> None:
        self.c, self.far = closing_speed(config), reinforcement_far(config)
        self.near, self.dt = config.capture_radius, config.dt

    def __call__(self, obs: Any, next_obs: Any) -> float:
        d0, d1 = float(obs[_D]), float(next_obs[_D])
        return reinforcement(d1, (d1 - d0) / self.dt, self.c, self.near, self.far)

    def batch(self, obs: Any, next_obs: Any) -> Any:
        """The same for rows of observations (k, SIZE): a (k,) array."""
        d0, d1 = obs[:, _D].astype(np.float64), next_obs[:, _D].astype(np.float64)
        return reinforcement(d1, (d1 - d0) / self.dt, self.c, self.near, self.far, xp=np)


def step_rewards(
    config: GameConfig,
    names: list[str],
    playing: list[int],
    before: list[tuple[float, ...]],
    after: list[tuple[float, ...]],
    dt: float,
    closing: float,
    far: float,
) -> dict[str, float]:
    """The single env's step rewards from the observations before and after the step,
    relative to the same opponents: Eqs 43-45 for pursuers (DeltaD over the step, D_dot =
    DeltaD / dt), progress for evaders. ``closing``, ``far``: ``closing_speed`` and
    ``reinforcement_far`` of ``config``."""
    n_p, near, no_target = config.n_pursuers, config.capture_radius, config.target is None
    rewards: dict[str, float] = {}
    for i in playing:
        d0, d1 = before[i][_D], after[i][_D]
        if i < n_p:
            rewards[names[i]] = reinforcement(d1, (d1 - d0) / dt, closing, near, far)
        else:
            target_change = None if no_target else after[i][_T] - before[i][_T]
            rewards[names[i]] = evader_progress(d1 - d0, target_change, config)
    weight = config.step_reward_weight
    if weight != 1.0:  # the terminal terms come after, unweighted (twocars.rules)
        for name in rewards:
            rewards[name] *= weight
    return rewards
