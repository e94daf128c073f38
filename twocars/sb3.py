"""Stable-Baselines3 ``VecEnv`` adapter of the batched arenas (``twocars.batch``).

``BatchedVecEnv(num_envs, learner="pursuer_0")`` is one car's view of ``num_envs`` games in
one pymunk space, in SB3's conventions: a finished game is reset in the same step, its last
observation in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
set on a time out. The other cars follow ``twocars.single_agent.scripted_policies`` (or the
``policies`` given; a policy with an array version ``batch(rows)`` is applied to every game
at once). Games start from ``starts`` in order, then from the seeded sampler. With
``scale=True`` observations are mapped from their bounds to [-1, 1]
(``twocars.observation.Normalizer``, as ``normalize=True`` in the Gymnasium views); with
``scale=Normalizer(...)`` by that map instead (e.g. tighter spans for some entries). With
``base`` (a policy with ``batch``) the learner's actions are corrections: its car steers
``clip(base.batch(obs) + action, -1, 1)``, ``obs`` its own unscaled observation (a residual
policy, ``baselines.ppo_residual``). Needs
stable-baselines3 (``pip install 'twocars[rl]'``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from twocars.batch import BatchGame
from twocars.config import GameConfig, make_config
from twocars.observation import Normalizer, bounds
from twocars.policies import Policy, steer_many
from twocars.single_agent import scripted_policies
from twocars.starts import Start, StartPool, start_poses


class BatchedVecEnv(VecEnv):
    """One car's view of batched arenas as an SB3 ``VecEnv``."""

    render_mode = None

    def __init__(
        self,
        num_envs: int,
        config: GameConfig | None = None,
        seed: int | None = None,
        learner: str = "pursuer_0",
        policies: Mapping[str, Policy] | None = None,
        starts: Sequence[Start] = (),
        scale: bool | Normalizer = False,
        base: Any = None,
    ) -> None:
        self.config = config if config is not None else make_config()
        others = scripted_policies(self.config, learner, policies)
        self.game = BatchGame(self.config, num_envs)
        self.learner = learner
        if base is not None and not callable(getattr(base, "batch", None)):
            raise TypeError(f"base must have an array version batch(rows), got {base!r}")
        self._base = base
        self._car = self.config.agents.index(learner)
        low, high = bounds(self.config)
        if isinstance(scale, Normalizer):
            self._normalize: Normalizer | None = scale
        else:
            self._normalize = Normalizer(low, high) if scale else None
        space = spaces.Box(-1.0, 1.0, low.shape, np.float32) if scale else spaces.Box(low, high)
        super().__init__(num_envs, space, spaces.Box(-1.0, 1.0, (1,), np.float32))
        self._rest = [k for k, a in enumerate(self.config.agents) if a != learner]
        self._laws = [others[self.config.agents[k]] for k in self._rest]
        self._pool = StartPool(self.config, np.random.default_rng(seed), max(num_envs, 1024))
        self._starts, self._next = list(starts), 0
        self._actions = np.zeros(num_envs)
        self._obs = np.zeros((num_envs, self.game.n_cars, len(low)), np.float32)

    def _restart(self, which: np.ndarray) -> None:
        """Restart arenas ``which`` from the next given starts, then from the sampler."""
        given = self._starts[self._next : self._next + len(which)]
        self._next += len(given)
        poses = start_poses(self.config, given)
        drawn = self._pool.take(len(which) - len(given))
        self.game.reset_poses(np.concatenate([poses, drawn]), which)

    def _view(self, obs: np.ndarray) -> np.ndarray:
        own = obs[:, self._car]
        return own.astype(np.float32) if self._normalize is None else self._normalize(own)

    def reset(self) -> np.ndarray:
        self._restart(np.arange(self.num_envs))
        self._obs = self.game.observe()
        return self._view(self._obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        if self._base is not None:  # a correction to the base law's steering
            own = self._obs[:, self._car]
            self._actions = np.clip(self._base.batch(own) + self._actions, -1.0, 1.0)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        game, car = self.game, self._car
        rest = self._rest
        steering = np.zeros((self.num_envs, game.n_cars))
        steering[:, rest] = steer_many(
            self._laws, self._obs[:, rest], game.alive[:, rest], game.steps
        )
        steering[:, car] = self._actions
        obs, rewards, terminated, truncated, outcome = game.step(steering)
        done = terminated[:, car] | truncated[:, car]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            last = self._view(obs)
            for i in np.flatnonzero(done):
                infos[i] = {
                    "terminal_observation": last[i],
                    "TimeLimit.truncated": bool(truncated[i, car]),
                    "outcome": int(outcome[i, car]),  # a code of twocars.OUTCOMES
                }
            fresh = np.flatnonzero(done)
            self._restart(fresh)
            obs[fresh] = game.observe(fresh)
        self._obs = obs
        return self._view(obs), rewards[:, car].astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._pool = StartPool(self.config, np.random.default_rng(seed), self._pool.size)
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
