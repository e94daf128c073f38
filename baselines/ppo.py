"""Stable-Baselines3 PPO on the Gymnasium single-agent views, behind the agent interface.

- Observation: the full observation vector scaled by its bounds to [-1, 1] (``Scaled``);
  ``obs_spans`` (name -> half-width) scales the entries it names by a span of its own: the
  bounds of ``los_rate`` and ``eps_dot`` (+-6.4 rad/s, the capture geometry's) put the
  game's rates (within +-0.2 rad/s) within +-0.03, where the net barely sees them.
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
- ``rewards`` changes the reward fields of the training games only
  (``agents.training.training_config``): ``{"step_reward_weight": 0.0}`` learns from the
  outcome alone, as the converged track does (the discounted terminal +-1 rewards the
  earliest capture; Eq. 45 rewards closing fast, not capturing soon). Evaluation plays the
  game as it is.
- Saving (``baselines.ppo_format``): like every agent, an ``.npz`` of plain arrays with the
  JSON header (``Agent.save``): the policy's ``state_dict`` (``policy.<key>``), Adam's moments
  (``optimizer.<i>.step|exp_avg|exp_avg_sq``), the observation scaling (``centre``,
  ``scale``) and ``num_timesteps``; the hyper-parameters (``n_envs``, ``ppo_kwargs`` with the
  net's ``net_arch`` and ``activation_fn`` by name) rebuild the network, without an env, and
  the weights are loaded into it (``Agent.load``, no pickle). SB3's own zip is refused when
  loading (its ``data`` entry is cloudpickle: loading it can run any code);
  ``PPOAgent.from_sb3_zip(path, trust=True)`` converts one you trust.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, cast

import gymnasium as gym
import numpy as np

from agents.base import Agent, AgentFileError, ArraySpec
from agents.registry import register
from agents.tracks import Converged
from agents.training import Checkpoints, TrainingReport, check_budget, training_config
from baselines.ppo_format import (
    ACTIVATIONS,
    MAX_PARAMETERS,
    MAX_ROLLOUT,
    POLICY_KWARGS,
    PPO_KWARGS,
    check_ppo_kwargs,
    check_spans,
    is_int,
    load_model_arrays,
    model_arrays,
    model_specs,
    read_sb3_zip,
    sb3_kwargs,
    sb3_ppo_kwargs,
)
from twocars.config import GameConfig
from twocars.observation import NAMES, SIZE, Normalizer, bounds
from twocars.policies import Policy
from twocars.single_agent import SingleAgentView
from twocars.starts import Start
from twocars.wrappers import Corrections, CycleStarts

__all__ = [
    "ACTIVATIONS",
    "BATCHED_FROM",
    "MAX_PARAMETERS",
    "MAX_ROLLOUT",
    "POLICY_KWARGS",
    "PPO_KWARGS",
    "CycleStarts",
    "PPOAgent",
    "Scaled",
]
BATCHED_FROM = 32
"""``vec_env="auto"`` uses batched arenas from this many envs on."""


class Scaled(gym.ObservationWrapper):
    """Observations divided by the bounds' half-widths, centred: every entry in [-1, 1]
    (or by the map ``normalize``: ``twocars.observation.Normalizer``)."""

    def __init__(self, env: gym.Env, normalize: Normalizer | None = None) -> None:
        super().__init__(env)
        space = cast(gym.spaces.Box, env.observation_space)
        self._normalize = normalize or Normalizer(space.low, space.high)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, space.low.shape, np.float32)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        return self._normalize(obs)


def _curve_callback(report: TrainingReport, clock: Checkpoints, count_games: bool) -> Any:
    """An SB3 callback feeding ``clock`` the env-steps played after every step of the
    envs and, if ``count_games``, counting the games finished into ``report``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            if count_games:
                report.games += int(np.sum(self.locals["dones"]))
            report.env_steps = int(self.num_timesteps)
            clock.check()
            return True

    return Curve()


@register("ppo")
class PPOAgent(Agent):
    """PPO (SB3) as a benchmark agent: trains through its own loop (``train``)."""

    name = "ppo"
    training = "own"  # SB3's loop
    batched = True
    benchmark_roles: ClassVar[tuple[str, ...]] = ("pursuer", "evader")  # it learns either side
    converged: ClassVar[Converged | None] = Converged(
        env_steps=1_000_000,
        hyperparameters={
            "n_envs": 64,
            "vec_env": "batched",
            "rewards": {"step_reward_weight": 0.0},
            "obs_spans": {"los_rate": 0.2, "eps_dot": 0.5},
            "ppo_kwargs": {
                "n_steps": 256,
                "batch_size": 1024,
                "n_epochs": 5,
                "learning_rate": 0.0005,
            },
        },
        measured="paper_1v1, 200 held-out starts, seeds 0/1/2: capture 0.995/1.000/1.000, "
        "time ratio 1.008/1.008/1.009, 38-59 s of training (2 cores, a load of about 4)",
    )
    """The converged track: 1M env-steps on 64 batched arenas, rollouts of 256 steps,
    minibatches of 1024, 5 epochs, lr 5e-4, SB3's default net (64-64 tanh), gamma 0.99; the
    rates scaled by ``obs_spans``, the outcome alone rewarded (``step_reward_weight`` 0). On
    paper_1v1's starts (seed 0): 0.995 from 750k on; without the span 0.88-0.895 up to 6M,
    without the reward change 0.965 at 1M, with ``log_std_init=-1`` 0.56 at 2M (README)."""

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
        rewards: dict[str, Any] | None = None,
        obs_spans: dict[str, float] | None = None,
    ) -> None:
        super().__init__(config, role)
        reason = self.unsupported(config, role)
        if reason:
            raise ValueError(reason)
        self.seed_value = seed
        for key, value in (
            ("n_envs", n_envs),
            ("steps_per_game", steps_per_game),
            ("torch_threads", torch_threads),
        ):
            if not is_int(value) or value < 1:
                raise ValueError(f"{key} must be an integer >= 1, got {value!r}")
        self.n_envs, self.steps_per_game, self.torch_threads = (
            int(n_envs),
            int(steps_per_game),
            int(torch_threads),
        )
        self.ppo_kwargs = check_ppo_kwargs(ppo_kwargs or {}, self.n_envs)
        if not isinstance(vec_env, str) or vec_env not in ("auto", "batched", "dummy"):
            raise ValueError(f"vec_env must be 'auto', 'batched' or 'dummy', got {vec_env!r}")
        if vec_env == "auto":
            vec_env = "batched" if self.n_envs >= BATCHED_FROM else "dummy"
        self.vec_env = "dummy" if config.realistic else vec_env  # batched: the ideal game
        self.rewards = dict(rewards or {})
        self._train_config = training_config(config, self.rewards)  # checks them
        self.model: Any = None
        self._blank: Any = None  # the net ``array_specs`` built for ``load_arrays``
        self.obs_spans = check_spans(obs_spans or {})
        low, high = bounds(config)
        self._centre, self._scale = (high + low) / 2, (high - low) / 2
        for name, half_width in self.obs_spans.items():
            self._scale[NAMES.index(name)] = half_width

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        n = config.n_pursuers if role == "pursuer" else config.n_evaders
        if n != 1:
            return "the PPO baseline drives one car (the Gymnasium views are single-agent)"
        return None

    def seed(self, seed: int | None) -> None:
        """The seed of the net's initialisation, its sampling and its envs' starts; a model
        that exists already (trained or loaded) is reseeded (SB3's ``set_random_seed``), so
        training on from it is the same for the same seed."""
        self.seed_value = seed
        if self.model is not None:
            self.model.set_random_seed(seed)

    def hyperparameters(self) -> dict[str, Any]:
        return {
            "n_envs": self.n_envs,
            "steps_per_game": self.steps_per_game,
            "torch_threads": self.torch_threads,
            "ppo_kwargs": self.ppo_kwargs,
            "vec_env": self.vec_env,
            "rewards": self.rewards,
            "obs_spans": self.obs_spans,
        }

    def _make_vec_env(self, opponents: Mapping[str, Policy] | None, starts: Sequence[Start]):
        from stable_baselines3.common.vec_env import DummyVecEnv

        learner, n, cfg, base = f"{self.role}_0", self.n_envs, self._train_config, self.base_law()
        if self.vec_env == "batched":
            from twocars.sb3 import BatchedVecEnv

            return BatchedVecEnv(
                n, cfg, seed=self.seed_value or 0, learner=learner, policies=opponents,
                starts=starts, scale=self._normalizer(), base=base,
            )  # fmt: skip

        def make(k: int):
            def thunk() -> gym.Env:
                view: gym.Env = SingleAgentView(learner, policies=opponents, config=cfg)
                if base is not None:
                    view = Corrections(view, base)
                wrapped = CycleStarts(view, starts[k::n])
                return Scaled(wrapped, self._normalizer())

            return thunk

        vec = DummyVecEnv([make(k) for k in range(n)])
        vec.seed(self.seed_value or 0)
        return vec

    def train(
        self,
        games: int,
        opponents: Mapping[str, Policy] | None = None,
        starts: Sequence[Start] = (),
        seed: int = 0,
        progress: bool = False,
        *,
        env_steps: int | None = None,
        evaluate: Callable[[Agent], dict[str, Any]] | None = None,
        evaluate_every: int = 0,
    ) -> TrainingReport:
        """Train for ``games`` x ``steps_per_game`` env-steps (or ``env_steps``) against
        ``opponents`` (None: the scripted side of ``twocars.single_agent``), the envs cycling
        through ``starts``, then drawing from their own samplers, seeded by the agent's seed
        (not ``seed``); at least one rollout (``n_envs`` x ``n_steps``). ``evaluate`` every
        ``evaluate_every`` env-steps: the learning curve (``Agent.train``); the games
        counted are the games finished in training."""
        import torch
        from stable_baselines3 import PPO

        check_budget(games, env_steps)
        torch.set_num_threads(self.torch_threads)
        vec = self._make_vec_env(opponents, starts)
        kwargs = sb3_kwargs(self.ppo_kwargs)
        if self.model is None:
            self.model = PPO("MlpPolicy", vec, seed=self.seed_value, device="cpu", **kwargs)
        else:
            self.model.set_env(vec)
        budget = games * self.steps_per_game if env_steps is None else env_steps
        steps = max(budget, self.n_envs * kwargs["n_steps"])
        report = TrainingReport(games=games if env_steps is None else 0)
        clock = Checkpoints(self, report, evaluate, evaluate_every)
        callback = _curve_callback(report, clock, count_games=env_steps is not None)
        self.model.learn(total_timesteps=steps, progress_bar=progress, callback=callback)
        report.env_steps = int(self.model.num_timesteps)
        report.wall_time_s = clock.elapsed()
        return report

    def base_law(self) -> Any:
        """The law the actions correct (None: PPO steers on its own; a residual policy's
        fixed law, ``baselines.ppo_residual``)."""
        return None

    def _normalizer(self) -> Normalizer:
        """The observation map of training: the agent's centre and half-widths (as ``act``)."""
        return Normalizer.around(self._centre, self._scale)

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        return float(np.clip(self._action(obs, explore), -1.0, 1.0))

    def _action(self, obs: np.ndarray, explore: bool) -> float:
        """The policy's action for one observation (greedy unless ``explore``)."""
        if self.model is None:
            raise RuntimeError("the PPO agent has not been trained or loaded")
        scaled = ((obs - self._centre) / self._scale).astype(np.float32)
        action, _ = self.model.predict(scaled, deterministic=not explore)
        return float(action[0])

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy steering for a batch of observations (k, SIZE): one forward pass."""
        if self.model is None:
            raise RuntimeError("the PPO agent has not been trained or loaded")
        scaled = ((np.asarray(obs) - self._centre) / self._scale).astype(np.float32)
        action, _ = self.model.predict(scaled, deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64).reshape(len(scaled)), -1.0, 1.0)

    # ---- saving: plain arrays, the net rebuilt from the hyper-parameters (ppo_format) ------
    def _build_model(self) -> Any:
        """A fresh SB3 ``PPO`` of this agent's spaces, net and ``n_envs``, without an env (as
        SB3's own ``load`` does: the spaces set, then ``_setup_model``); ``set_env`` gives
        it one later (``train``)."""
        from stable_baselines3 import PPO

        model = PPO(
            "MlpPolicy",
            env=None,  # type: ignore[arg-type]
            seed=self.seed_value,
            device="cpu",
            _init_setup_model=False,
            **sb3_kwargs(self.ppo_kwargs),
        )
        model.observation_space = gym.spaces.Box(-1.0, 1.0, (SIZE,), np.float32)
        model.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        model.n_envs = self.n_envs
        model._setup_model()
        return model

    def array_specs(self) -> dict[str, ArraySpec]:
        """The model's arrays (``ppo_format.model_specs``) and the observation scaling, of the
        net the hyper-parameters build (built here, then filled by ``load_arrays``)."""
        model = self.model
        if model is None:
            model = self._blank = self._build_model()
        return {**model_specs(model), "centre": ((SIZE,), "f"), "scale": ((SIZE,), "f")}

    def arrays(self) -> dict[str, np.ndarray]:
        if self.model is None:
            raise RuntimeError("nothing to save: the PPO agent has not been trained")
        out = model_arrays(self.model)
        counter = out.pop("num_timesteps")
        out.update(
            centre=np.array(self._centre),  # its own dtype: act scales in it
            scale=np.array(self._scale),
            num_timesteps=counter,
        )
        return out

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """The weights into the net built by ``array_specs``; Adam's moments into its
        optimiser (so training can go on)."""
        model = self.model if self.model is not None else self._blank
        if model is None:
            model = self._build_model()
        for key, value in arrays.items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise ValueError(f"{key} must be finite")
        if not np.all(arrays["scale"] > 0):
            raise ValueError("scale must be > 0")
        load_model_arrays(model, arrays)
        self._centre = arrays["centre"].astype(self._centre.dtype)
        self._scale = arrays["scale"].astype(self._scale.dtype)
        self.model, self._blank = model, None

    @classmethod
    def from_sb3_zip(
        cls,
        path: str | os.PathLike[str],
        trust: bool = False,
        config: GameConfig | None = None,
        role: str = "pursuer",
    ) -> PPOAgent:
        """Convert a model in SB3's own zip format (``model.save``) for ``role`` in ``config``;
        ``save`` it to get a file that ``Agent.load`` reads. SB3's zip stores cloudpickle,
        which can run any code when read: ``trust=True`` is required, for a file you made or
        trust. The net is rebuilt from the model's hyper-parameters and its weights loaded
        into it, as ``Agent.load`` will."""
        if not trust:
            raise AgentFileError(
                f"{path}: an SB3 zip holds cloudpickle, which can run any code when loaded; "
                "pass trust=True only for a file you trust"
            )
        model = read_sb3_zip(path)
        try:
            agent = cls(
                config or GameConfig(), role, n_envs=model.n_envs, ppo_kwargs=sb3_ppo_kwargs(model)
            )
        except (TypeError, ValueError) as err:
            raise AgentFileError(f"{path}: cannot convert this model: {err}") from err
        agent.model = model
        arrays = agent.arrays()
        agent.model = None
        specs = agent.array_specs()
        if {k: v[0] for k, v in specs.items()} != {k: a.shape for k, a in arrays.items()}:
            raise AgentFileError(f"{path}: the rebuilt net does not match the model's")
        agent.load_arrays(arrays)
        return agent
