"""Gymnasium single-agent views of the game: one learner, every other car scripted.

``twocars/Pursuer-v0``: the learner is ``pursuer_0``; evaders follow the paper's
target-seeking law (``flee`` in the classic game). ``twocars/Evader-v0``: the learner is
``evader_0`` against pure-pursuit pursuers. Any other ``policies`` can be given per agent.
Observation, action and reward are the learner's in the parallel env (``normalize=True``:
the observation mapped from its bounds to [-1, 1], ``twocars.observation.Normalizer``); the
episode terminates when the learner's game is decided and truncates at ``max_cycles``.

Episode length: the game truncates itself after ``max_cycles`` steps (default 500), with
outcome ``time_out`` in the info. Both ids are registered with ``max_episode_steps`` = 500,
the game's default ``max_cycles``, so by default ``gymnasium.make``'s ``TimeLimit`` and the
game truncate at the same step. To change the length, pass ``max_cycles=N``: the game
truncates itself (outcome ``time_out``); above 500 also pass ``max_episode_steps=N`` (or -1:
no ``TimeLimit``). ``gymnasium.make(..., max_episode_steps=N)`` alone also gives episodes
of at most N steps, but Gymnasium's ``TimeLimit`` does not tell the env, so when N is below
``max_cycles`` the last info still says outcome 0 (playing). The vector entry points
(``twocars.vector``) get ``max_episode_steps`` from ``make_vec`` and cap ``max_cycles`` with
it: there the game always truncates itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from twocars.config import ENV_KEYWORDS, GameConfig, check_keywords
from twocars.env import PursuitEvasionEnv
from twocars.observation import Normalizer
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
    """The parallel env seen by one learner (``learner``), the others driven by policies.
    ``normalize=True``: observations mapped from their bounds to [-1, 1]. Other keyword
    arguments go to ``PursuitEvasionEnv`` (config fields, ``preset``, ``max_cycles``, ...)."""

    metadata: dict[str, Any] = {  # noqa: RUF012 - as gymnasium declares it (per instance)
        "render_modes": list(PursuitEvasionEnv.metadata["render_modes"]),
        "render_fps": PursuitEvasionEnv.metadata["render_fps"],
    }

    def __init__(
        self,
        learner: str = "pursuer_0",
        policies: Mapping[str, Policy] | None = None,
        config: GameConfig | None = None,
        render_mode: str | None = None,
        normalize: bool = False,
        **kwargs: Any,
    ) -> None:
        check_keywords(kwargs, ("learner", "policies", "normalize", *ENV_KEYWORDS))
        self.game = PursuitEvasionEnv(config, render_mode=render_mode, **kwargs)
        self.policies = scripted_policies(self.game.config, learner, policies)
        self.learner = learner
        space = self.game.observation_space(learner)
        self._normalize = Normalizer(space.low, space.high) if normalize else None
        if normalize:
            space = gym.spaces.Box(-1.0, 1.0, space.shape, dtype=np.float32)
        self.observation_space = space
        self.action_space = self.game.action_space(learner)
        self.render_mode = render_mode
        self._obs: dict[str, np.ndarray] = {}

    @property
    def config(self) -> GameConfig:
        return self.game.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._obs, infos = self.game.reset(seed=seed, options=options)
        return self._view(self._obs[self.learner]), infos[self.learner]

    def _view(self, obs: np.ndarray) -> np.ndarray:
        return obs if self._normalize is None else self._normalize(obs)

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
            self._view(obs[learner]),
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
