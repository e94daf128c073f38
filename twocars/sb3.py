"""Stable-Baselines3 ``VecEnv`` adapter of the batched arenas (``twocars.batch``).

``BatchedPursuerVecEnv(num_envs)`` is the pursuer's view of ``num_envs`` games in one pymunk
space, in SB3's conventions: a finished game is reset in the same step, its last
observation in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
set on a time out. The other cars follow the scripted laws of ``twocars.single_agent``.
Needs stable-baselines3 (``pip install 'twocars[rl]'``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from twocars.batch import OUTCOMES, BatchGame, steer_many
from twocars.config import GameConfig, make_config
from twocars.observation import bounds
from twocars.policies import default_evader, pure_pursuit
from twocars.starts import sample_start


class BatchedPursuerVecEnv(VecEnv):
    """The pursuer's view of batched arenas as an SB3 ``VecEnv``."""

    render_mode = None

    def __init__(self, num_envs: int, config: GameConfig | None = None, seed: int | None = None):
        self.config = config if config is not None else make_config()
        self.game = BatchGame(self.config, num_envs)
        low, high = bounds(self.config)
        super().__init__(
            num_envs,
            spaces.Box(low, high, dtype=np.float32),
            spaces.Box(-1.0, 1.0, (1,), np.float32),
        )
        cfg = self.config
        self._others = [
            pure_pursuit(cfg) if a.startswith("pursuer") else default_evader(cfg)
            for a in cfg.agents[1:]
        ]
        self._rng = np.random.default_rng(seed)
        self._actions = np.zeros((num_envs, 1))
        self._obs = np.zeros((num_envs, self.game.n_cars, len(low)), np.float32)

    def _starts(self, n: int) -> list:
        return [sample_start(self.config, self._rng) for _ in range(n)]

    def reset(self) -> np.ndarray:
        self.game.reset(self._starts(self.num_envs))
        self._obs = self.game.observe()
        return self._obs[:, 0].copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 1)

    def step_wait(self):
        game = self.game
        steering = np.concatenate(
            [self._actions, steer_many(self._others, self._obs[:, 1:], game.alive[:, 1:])], axis=1
        )
        obs, rewards, terminated, truncated, outcome = game.step(steering)
        done = terminated[:, 0] | truncated[:, 0]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            for i in np.flatnonzero(done):
                infos[i] = {
                    "terminal_observation": obs[i, 0].copy(),
                    "TimeLimit.truncated": bool(truncated[i, 0]),
                    "outcome": OUTCOMES[int(outcome[i, 0])],
                }
            game.reset(self._starts(int(done.sum())), mask=done)
            obs = game.observe()
        self._obs = obs
        return obs[:, 0].copy(), rewards[:, 0].astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:  # type: ignore[override]
        self._rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any
    ) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
