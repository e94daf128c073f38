"""Residual PPO: PPO learning a correction to a fixed steering law.

The car steers ``clip(law(obs) + a, -1, 1)``, ``a`` PPO's action in [-1, 1]. The policy's
mean starts near zero (SB3 initialises the action layer with gain 0.01), so before training
the greedy agent is the law itself, proportional navigation by default; training moves it
only where a correction pays. This is how the population-trained pursuer starts from pn's
play rather than from scratch (``benchmarks.population``): pn already captures every
capturable start of the scripted evader, and its best responses beat it by luring it out
of the arena, which a correction near the walls can undo.

Everything else is ``baselines.ppo``'s: the observation scaling, the training envs (the
correction applied by ``twocars.sb3.BatchedVecEnv(base=...)`` on batched arenas, by
``twocars.wrappers.Corrections`` on the Gymnasium view), the converged track's settings, and
the file format; the law is saved by name and hyper-parameters and rebuilt on loading.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from agents.registry import make_agent, register
from agents.tracks import Converged
from baselines.ppo import PPOAgent
from twocars.config import GameConfig

LOG_STD = -1.0
"""The exploration noise's initial log standard deviation (0.37 of the steering range: SB3's
default 0, a standard deviation of 1, would bury the law in noise while it learns)."""


@register("ppo_residual")
class ResidualPPOAgent(PPOAgent):
    """PPO correcting a fixed law (``base``, a batched agent's name, with ``base_kwargs``)."""

    name = "ppo_residual"
    benchmark_roles: ClassVar[tuple[str, ...]] = ()  # not in the suites: the population's
    converged: ClassVar[Converged | None] = None

    def __init__(
        self,
        config: GameConfig,
        role: str = "pursuer",
        seed: int | None = None,
        base: str = "pn",
        base_kwargs: dict[str, Any] | None = None,
        **ppo: Any,
    ) -> None:
        kwargs = dict(ppo.pop("ppo_kwargs", None) or {})
        policy = dict(kwargs.get("policy_kwargs") or {})
        policy.setdefault("log_std_init", LOG_STD)
        kwargs["policy_kwargs"] = policy
        super().__init__(config, role, seed, ppo_kwargs=kwargs, **ppo)
        if not isinstance(base, str):
            raise TypeError(f"base must be an agent's name, got {base!r}")
        if base_kwargs is not None and not isinstance(base_kwargs, dict):
            raise TypeError(f"base_kwargs must be a dict, got {base_kwargs!r}")
        self.base, self.base_kwargs = base, dict(base_kwargs or {})
        self.law = make_agent(base, config, role=role, **self.base_kwargs)
        if not self.law.batched or self.law.training != "none":
            raise ValueError(f"base must be a fixed law with a batched act, got {base!r}")

    def hyperparameters(self) -> dict[str, Any]:
        return {**super().hyperparameters(), "base": self.base, "base_kwargs": self.base_kwargs}

    def base_law(self) -> Any:
        return self.law

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        return float(np.clip(self.law.act(obs) + self._action(obs, explore), -1.0, 1.0))

    def batch(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.law.batch(np.asarray(obs)) + super().batch(obs), -1.0, 1.0)
