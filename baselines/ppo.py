"""Stable-Baselines3 PPO on the Gymnasium single-agent views, behind the agent interface.

- Observation: the full observation vector scaled by its bounds to [-1, 1] (``Scaled``).
- Training: ``n_envs`` games at once, seeded, torch limited to ``torch_threads`` threads,
  the games cycling through the run's training starts. ``vec_env="batched"`` plays them on
  batched arenas in one pymunk space (``twocars.sb3.BatchedVecEnv``); ``"dummy"`` on copies
  of the Gymnasium view in a ``DummyVecEnv`` (processes would cost more than they save on 2
  cores); ``"auto"`` (the default) picks batched arenas from ``BATCHED_FROM`` envs on, where
  they are faster (measured, env-steps/s with random actions: 8 envs 20k batched against
  38k dummy, 16: 35k / 38k, 32: 67k / 39k, 64: 101k / 39k), and always the dummy one under
  realism options. The budget is counted in env-steps (``steps_per_game`` x games for the
  benchmark's game budgets).
- The other side is scripted (``twocars.single_agent``), or any policy given per agent.
- Saving: SB3's own zip format (``model.save``: a zip of the torch weights and a JSON of
  the hyper-parameters), written atomically; ``PPOAgent.load`` reads it with SB3.
"""

from __future__ import annotations

import os
import tempfile
import time
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Agent, AgentFileError
from agents.registry import register
from agents.training import TrainingReport
from twocars.config import GameConfig
from twocars.observation import bounds
from twocars.policies import Policy
from twocars.single_agent import SingleAgentView
from twocars.starts import Start

BATCHED_FROM = 32
"""``vec_env="auto"`` uses batched arenas from this many envs on."""


class Scaled(gym.ObservationWrapper):
    """Observations divided by the bounds' half-widths, centred: every entry in [-1, 1]."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        low, high = env.observation_space.low, env.observation_space.high
        self._centre = (high + low) / 2
        self._scale = (high - low) / 2
        self.observation_space = gym.spaces.Box(-1.0, 1.0, low.shape, np.float32)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        return ((obs - self._centre) / self._scale).astype(np.float32)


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


@register("ppo")
class PPOAgent(Agent):
    """PPO (SB3) as a benchmark agent: trains through its own loop (``train``)."""

    name = "ppo"
    learns = True
    own_training = True

    def __init__(
        self,
        config: GameConfig,
        role: str = "pursuer",
        seed: int | None = None,
        n_envs: int = 8,
        steps_per_game: int = 65,
        torch_threads: int = 1,
        ppo_kwargs: dict[str, Any] | None = None,
        vec_env: str = "auto",
    ) -> None:
        super().__init__(config, role)
        reason = self.unsupported(config, role)
        if reason:
            raise ValueError(reason)
        self.seed_value = seed
        self.n_envs, self.steps_per_game, self.torch_threads = (
            int(n_envs),
            int(steps_per_game),
            int(torch_threads),
        )
        self.ppo_kwargs = dict(ppo_kwargs or {})
        if vec_env not in ("auto", "batched", "dummy"):
            raise ValueError(f"vec_env must be 'auto', 'batched' or 'dummy', got {vec_env!r}")
        if vec_env == "auto":
            vec_env = "batched" if self.n_envs >= BATCHED_FROM else "dummy"
        self.vec_env = "dummy" if config.realistic else vec_env  # batched: the ideal game
        self.model: Any = None
        low, high = bounds(config)
        self._centre, self._scale = (high + low) / 2, (high - low) / 2

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        n = config.n_pursuers if role == "pursuer" else config.n_evaders
        if n != 1:
            return "the PPO baseline drives one car (the Gymnasium views are single-agent)"
        return None

    def seed(self, seed: int | None) -> None:
        self.seed_value = seed

    def hyperparameters(self) -> dict[str, Any]:
        return {
            "n_envs": self.n_envs,
            "steps_per_game": self.steps_per_game,
            "torch_threads": self.torch_threads,
            "ppo_kwargs": self.ppo_kwargs,
            "vec_env": self.vec_env,
        }

    def _make_vec_env(self, opponents: Mapping[str, Policy] | None, starts: Sequence[Start]):
        from stable_baselines3.common.vec_env import DummyVecEnv

        learner = f"{self.role}_0"
        n = self.n_envs
        if self.vec_env == "batched":
            from twocars.sb3 import BatchedVecEnv

            return BatchedVecEnv(
                n, self.config, seed=self.seed_value or 0, learner=learner, policies=opponents,
                starts=starts, scale=True,
            )  # fmt: skip

        def make(k: int):
            def thunk() -> gym.Env:
                view = SingleAgentView(learner, policies=opponents, config=self.config)
                wrapped = CycleStarts(view, starts[k::n])
                return Scaled(wrapped)

            return thunk

        vec = DummyVecEnv([make(k) for k in range(n)])
        vec.seed(self.seed_value or 0)
        return vec

    def train(
        self,
        games: int,
        opponents: Mapping[str, Policy] | None = None,
        starts: Sequence[Start] = (),
        progress: bool = False,
    ) -> TrainingReport:
        """Train for ``games`` x ``steps_per_game`` env-steps."""
        import torch
        from stable_baselines3 import PPO

        torch.set_num_threads(self.torch_threads)
        vec = self._make_vec_env(opponents, starts)
        kwargs = {
            "n_steps": 256,
            "batch_size": 256,
            "learning_rate": 3e-4,
            "gamma": 0.99,
            "verbose": 0,
            **self.ppo_kwargs,
        }
        if self.model is None:
            self.model = PPO("MlpPolicy", vec, seed=self.seed_value, device="cpu", **kwargs)
        else:
            self.model.set_env(vec)
        steps = max(games * self.steps_per_game, self.n_envs * kwargs["n_steps"])
        t0 = time.perf_counter()
        self.model.learn(total_timesteps=steps, progress_bar=progress)
        report = TrainingReport(games=games, env_steps=int(self.model.num_timesteps))
        report.wall_time_s = time.perf_counter() - t0
        return report

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        if self.model is None:
            raise RuntimeError("the PPO agent has not been trained or loaded")
        scaled = ((obs - self._centre) / self._scale).astype(np.float32)
        action, _ = self.model.predict(scaled, deterministic=not explore)
        return float(np.clip(action[0], -1.0, 1.0))

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy steering for a batch of observations (k, SIZE): one forward pass."""
        if self.model is None:
            raise RuntimeError("the PPO agent has not been trained or loaded")
        scaled = ((np.asarray(obs) - self._centre) / self._scale).astype(np.float32)
        action, _ = self.model.predict(scaled, deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64).reshape(len(scaled)), -1.0, 1.0)

    def save(self, path: str | os.PathLike[str]) -> None:
        """SB3's zip format, written to a temporary file and renamed."""
        if self.model is None:
            raise RuntimeError("nothing to save: the PPO agent has not been trained")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".zip")
        os.close(fd)
        try:
            self.model.save(tmp)
            os.replace(tmp, path)
        finally:
            Path(tmp).unlink(missing_ok=True)

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], config: GameConfig | None = None, role: str = "pursuer"
    ) -> PPOAgent:  # type: ignore[override]
        from stable_baselines3 import PPO

        agent = cls(config or GameConfig(), role)
        try:
            agent.model = PPO.load(path, device="cpu")
        except (ValueError, KeyError, OSError, EOFError, zipfile.BadZipFile) as err:
            raise AgentFileError(f"{path} is not a readable SB3 PPO file: {err}") from err
        expected = agent._scale.shape
        if agent.model.observation_space.shape != expected:
            raise AgentFileError(
                f"{path} was trained on observations of shape {agent.model.observation_space.shape}, not {expected}"
            )
        return agent
