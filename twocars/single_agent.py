"""Gymnasium single-agent views of the game: one learner, every other car scripted.

``twocars/Pursuer-v0``: the learner is ``pursuer_0``; evaders follow the paper's
target-seeking law (``flee`` in the classic game). ``twocars/Evader-v0``: the learner is
``evader_0`` against pure-pursuit pursuers. Any other ``policies`` can be given per agent.
Observation, action and reward are the learner's in the parallel env; the episode
terminates when the learner's game is decided and truncates at ``max_cycles``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from twocars.config import GameConfig
from twocars.env import PursuitEvasionEnv
from twocars.policies import Policy, default_evader, pure_pursuit


def scripted_policies(
    config: GameConfig, learner: str, policies: Mapping[str, Policy] | None = None
) -> dict[str, Policy]:
    """A policy for every car but ``learner``: pure pursuit for pursuers, the default evader
    law for evaders, replaced by ``policies`` where given (a name not scripted is an error)."""
    if learner not in config.agents:
        raise ValueError(f"unknown learner {learner!r}; agents are {list(config.agents)}")
    scripted = {
        a: (pure_pursuit(config) if a.startswith("pursuer") else default_evader(config))
        for a in config.agents
        if a != learner
    }
    for name, policy in (policies or {}).items():
        if name not in scripted:
            raise ValueError(
                f"policy for {name!r}, which is not a scripted agent: {sorted(scripted)}"
            )
        scripted[name] = policy
    return scripted


class SingleAgentView(gym.Env):
    """The parallel env seen by one learner (``learner``), the others driven by policies."""

    def __init__(
        self,
        learner: str = "pursuer_0",
        policies: Mapping[str, Policy] | None = None,
        config: GameConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        self.game = PursuitEvasionEnv(config, render_mode=render_mode, **kwargs)
        self.policies = scripted_policies(self.game.config, learner, policies)
        self.learner = learner
        self.observation_space = self.game.observation_space(learner)
        self.action_space = self.game.action_space(learner)
        self.render_mode = render_mode
        self.metadata = PursuitEvasionEnv.metadata
        self._obs: dict[str, np.ndarray] = {}

    @property
    def config(self) -> GameConfig:
        return self.game.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._obs, infos = self.game.reset(seed=seed, options=options)
        return self._obs[self.learner], infos[self.learner]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        game, learner = self.game, self.learner
        if learner not in game.agents:
            raise RuntimeError("step() after the episode ended: call reset() first")
        actions: dict[str, Any] = {learner: action}
        for name in game.agents:
            if name != learner:
                actions[name] = np.array([self.policies[name](self._obs[name])], dtype=np.float32)
        obs, rewards, terms, truncs, infos = game.step(actions)
        self._obs = obs
        # other cars may have finished while the learner plays on: they leave ``agents``
        return (
            obs[learner],
            float(rewards[learner]),
            bool(terms[learner]),
            bool(truncs[learner]),
            infos[learner],
        )

    def render(self) -> np.ndarray | None:
        return self.game.render()

    def close(self) -> None:
        self.game.close()


class PursuerEnv(SingleAgentView):
    """``twocars/Pursuer-v0``: learn the pursuer against the paper's scripted evader."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__("pursuer_0", render_mode=render_mode, **kwargs)


class EvaderEnv(SingleAgentView):
    """``twocars/Evader-v0``: learn the evader against pure-pursuit pursuers."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__("evader_0", render_mode=render_mode, **kwargs)
