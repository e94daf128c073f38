"""A Gymnasium ``VectorEnv`` of the pursuer's view on batched arenas (``twocars.batch``).

``gymnasium.make_vec("twocars/Pursuer-v0", num_envs=4096,
vectorization_mode="vector_entry_point")`` returns it: ``num_envs`` games in one pymunk
space, the learner being each game's ``pursuer_0`` and every other car following the
scripted laws of ``twocars.single_agent`` (applied car by car). Autoreset mode: next step
(Gymnasium's default): the step after a game ends resets it, ignoring that step's action,
and returns its first observation with reward 0. ``infos`` holds, per game, ``outcome``
(the code of ``twocars.batch.OUTCOMES``, 0 while playing) and its mask ``_outcome``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from twocars.batch import BatchGame, steer_many
from twocars.config import GameConfig, make_config
from twocars.observation import bounds
from twocars.single_agent import scripted_policies
from twocars.starts import StartPool


class PursuerVectorEnv(VectorEnv):
    """``num_envs`` pursuer views of the game on batched arenas."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self, num_envs: int = 1, config: GameConfig | None = None, **overrides: Any
    ) -> None:
        overrides.pop("max_episode_steps", None)
        self.config = config if config is not None else make_config(**overrides)
        self.num_envs = int(num_envs)
        self.game = BatchGame(self.config, self.num_envs)
        low, high = bounds(self.config)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        others = scripted_policies(self.config, "pursuer_0")
        self._scripted = [others.get(a) for a in self.config.agents]
        self._starts = StartPool(self.config, np.random.default_rng(), max(self.num_envs, 1024))
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._reset_done = False
        self._obs = np.zeros((self.num_envs, self.game.n_cars, len(low)), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._starts = StartPool(self.config, np.random.default_rng(seed), self._starts.size)
        starts = (options or {}).get("initial_state")
        everyone = np.arange(self.num_envs)
        if starts is None:
            self.game.reset_poses(self._starts.take(self.num_envs), everyone)
        else:  # one start (a dict or a named one) for every game, or a list of one per game
            one = isinstance(starts, str | Mapping)
            starts = [starts] * self.num_envs if one else list(starts)
            self.game.reset(starts)
        self._reset_done = True
        self._done[:] = False
        self._obs = self.game.observe()
        return self._obs[:, 0].copy(), {}

    def step(self, actions: np.ndarray):
        if not self._reset_done:
            raise RuntimeError("step() before reset(): call reset() first")
        actions = np.asarray(actions)
        if (
            actions.shape not in ((self.num_envs,), (self.num_envs, 1))
            or actions.dtype.kind not in "fiu"
        ):
            raise ValueError(
                f"actions must be real numbers of shape ({self.num_envs}, 1) or "
                f"({self.num_envs},), got {actions.dtype} of shape {actions.shape}"
            )
        actions = actions.astype(np.float64).reshape(self.num_envs, 1)
        steering = steer_many(self._scripted[1:], self._obs[:, 1:], self.game.alive[:, 1:])
        steering = np.concatenate([np.zeros((self.num_envs, 1)), steering], axis=1)
        steering[:, 0] = actions[:, 0]
        steering[self._done] = 0.0
        obs, rewards, terminated, truncated, outcome = self.game.step(steering)
        reward = rewards[:, 0].copy()
        term, trunc = terminated[:, 0].copy(), truncated[:, 0].copy()
        code = outcome[:, 0].copy()
        if self._done.any():  # next-step autoreset of the games that ended last step
            which = self._done
            fresh = np.flatnonzero(which)
            self.game.reset_poses(self._starts.take(len(fresh)), fresh)
            obs[fresh] = self.game.observe(fresh)
            reward[which], term[which], trunc[which], code[which] = 0.0, False, False, 0
        self._done = term | trunc
        self._obs = obs
        infos = {"outcome": code, "_outcome": code > 0}
        return obs[:, 0].copy(), reward, term, trunc, infos
