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
- Saving: like every agent, an ``.npz`` of plain arrays with the JSON header
  (``Agent.save``): the policy's ``state_dict`` (``policy.<key>``), Adam's moments
  (``optimizer.<i>.step|exp_avg|exp_avg_sq``), the observation scaling (``centre``,
  ``scale``) and ``num_timesteps``; the hyper-parameters (``n_envs``, ``ppo_kwargs`` with the
  net's ``net_arch`` and ``activation_fn`` by name) rebuild the network, without an env, and
  the weights are loaded into it (``Agent.load``, no pickle). SB3's own zip is refused when
  loading (its ``data`` entry is cloudpickle: loading it can run any code);
  ``PPOAgent.from_sb3_zip(path, trust=True)`` converts one you trust.
"""

from __future__ import annotations

import itertools
import math
import os
import time
import zipfile
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Agent, AgentFileError, ArraySpec, check_counter
from agents.registry import register
from agents.training import TrainingReport
from twocars.config import GameConfig
from twocars.observation import SIZE, bounds
from twocars.policies import Policy
from twocars.single_agent import SingleAgentView
from twocars.starts import Start

BATCHED_FROM = 32
"""``vec_env="auto"`` uses batched arenas from this many envs on."""
MAX_ROLLOUT = 2**20
"""Cap on ``n_envs * n_steps`` (the rollout buffer is allocated when the model is built)."""
MAX_PARAMETERS = 8_000_000
"""Cap on the policy's parameters (``net_arch``), checked before the net is built."""
ACTIVATIONS = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "leaky_relu": "LeakyReLU",
    "elu": "ELU",
    "gelu": "GELU",
    "silu": "SiLU",
    "sigmoid": "Sigmoid",
}
"""``policy_kwargs["activation_fn"]`` by name: the ``torch.nn`` class of each."""
_NUMBER, _INT, _BOOL, _STR = (int, float), (int,), (bool,), (str,)
PPO_KWARGS: dict[str, tuple[tuple[type, ...], bool]] = {
    "learning_rate": (_NUMBER, False),
    "n_steps": (_INT, False),
    "batch_size": (_INT, False),
    "n_epochs": (_INT, False),
    "gamma": (_NUMBER, False),
    "gae_lambda": (_NUMBER, False),
    "clip_range": (_NUMBER, False),
    "clip_range_vf": (_NUMBER, True),
    "normalize_advantage": (_BOOL, False),
    "ent_coef": (_NUMBER, False),
    "vf_coef": (_NUMBER, False),
    "max_grad_norm": (_NUMBER, False),
    "use_sde": (_BOOL, False),
    "sde_sample_freq": (_INT, False),
    "target_kl": (_NUMBER, True),
    "stats_window_size": (_INT, False),
    "verbose": (_INT, False),
}
"""The SB3 ``PPO`` arguments ``ppo_kwargs`` may set: (types, None allowed). Besides these,
``policy_kwargs`` with ``POLICY_KWARGS``. Everything is plain JSON, so it is saved."""
POLICY_KWARGS: dict[str, tuple[tuple[type, ...], bool]] = {
    "ortho_init": (_BOOL, False),
    "log_std_init": (_NUMBER, False),
    "share_features_extractor": (_BOOL, False),
}
"""``policy_kwargs`` entries besides ``net_arch`` (a list of widths, or ``{"pi": [...],
"vf": [...]}``) and ``activation_fn`` (a name of ``ACTIVATIONS`` or its torch class)."""
_DEFAULT_KWARGS = {
    "n_steps": 256,
    "batch_size": 256,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "verbose": 0,
}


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
        for key, value in (
            ("n_envs", n_envs),
            ("steps_per_game", steps_per_game),
            ("torch_threads", torch_threads),
        ):
            if not _is_int(value) or value < 1:
                raise ValueError(f"{key} must be an integer >= 1, got {value!r}")
        self.n_envs, self.steps_per_game, self.torch_threads = (
            int(n_envs),
            int(steps_per_game),
            int(torch_threads),
        )
        self.ppo_kwargs = _check_ppo_kwargs(ppo_kwargs or {}, self.n_envs)
        if not isinstance(vec_env, str) or vec_env not in ("auto", "batched", "dummy"):
            raise ValueError(f"vec_env must be 'auto', 'batched' or 'dummy', got {vec_env!r}")
        if vec_env == "auto":
            vec_env = "batched" if self.n_envs >= BATCHED_FROM else "dummy"
        self.vec_env = "dummy" if config.realistic else vec_env  # batched: the ideal game
        self.model: Any = None
        self._blank: Any = None  # the net ``array_specs`` built for ``load_arrays``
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
        kwargs = self._sb3_kwargs()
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

    # ---- saving: plain arrays, the net rebuilt from the hyper-parameters -------------------
    def _sb3_kwargs(self) -> dict[str, Any]:
        """The arguments of SB3's ``PPO`` (the defaults, then ``ppo_kwargs`` resolved)."""
        kwargs = {**_DEFAULT_KWARGS, **self.ppo_kwargs}
        policy = dict(kwargs.get("policy_kwargs", {}))
        if "activation_fn" in policy:
            import torch

            policy["activation_fn"] = getattr(torch.nn, ACTIVATIONS[policy["activation_fn"]])
        if "policy_kwargs" in kwargs:
            kwargs["policy_kwargs"] = policy
        return kwargs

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
            **self._sb3_kwargs(),
        )
        model.observation_space = gym.spaces.Box(-1.0, 1.0, (SIZE,), np.float32)
        model.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        model.n_envs = self.n_envs
        model._setup_model()
        return model

    @staticmethod
    def _optimised(model: Any) -> list[Any]:
        """The optimiser's parameters, in the order of its ``state_dict``'s indices."""
        return [q for group in model.policy.optimizer.param_groups for q in group["params"]]

    def array_specs(self) -> dict[str, ArraySpec]:
        """The policy's tensors, Adam's state per parameter, the scaling and the counter, of
        the net the hyper-parameters build (built here, then filled by ``load_arrays``)."""
        model = self.model
        if model is None:
            model = self._blank = self._build_model()
        specs: dict[str, ArraySpec] = {
            f"policy.{k}": (tuple(v.shape), "f") for k, v in model.policy.state_dict().items()
        }
        for i, param in enumerate(self._optimised(model)):
            specs[f"optimizer.{i}.step"] = ((), "f")
            specs[f"optimizer.{i}.exp_avg"] = (tuple(param.shape), "f")
            specs[f"optimizer.{i}.exp_avg_sq"] = (tuple(param.shape), "f")
        specs.update(centre=((SIZE,), "f"), scale=((SIZE,), "f"), num_timesteps=((), "iu"))
        return specs

    def arrays(self) -> dict[str, np.ndarray]:
        if self.model is None:
            raise RuntimeError("nothing to save: the PPO agent has not been trained")
        model = self.model
        out = {
            f"policy.{k}": v.detach().cpu().numpy().copy()
            for k, v in model.policy.state_dict().items()
        }
        state = model.policy.optimizer.state
        for i, param in enumerate(self._optimised(model)):
            moments = state.get(param, {})
            out[f"optimizer.{i}.step"] = np.array(float(moments.get("step", 0.0)))
            for key in ("exp_avg", "exp_avg_sq"):
                value = moments.get(key)
                out[f"optimizer.{i}.{key}"] = (
                    np.zeros(tuple(param.shape), np.float32)
                    if value is None
                    else value.detach().cpu().numpy().copy()
                )
        out.update(
            centre=np.array(self._centre),  # its own dtype: act scales in it
            scale=np.array(self._scale),
            num_timesteps=np.array(int(model.num_timesteps), np.int64),
        )
        return out

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """The weights into the net built by ``array_specs``; Adam's moments into its
        optimiser (so training can go on)."""
        import torch

        model = self.model if self.model is not None else self._blank
        if model is None:
            model = self._build_model()
        for key, value in arrays.items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise ValueError(f"{key} must be finite")
        if not np.all(arrays["scale"] > 0):
            raise ValueError("scale must be > 0")
        blank = model.policy.state_dict()
        weights = {
            k: torch.as_tensor(arrays[f"policy.{k}"], dtype=v.dtype) for k, v in blank.items()
        }
        state: dict[int, dict[str, Any]] = {}
        for i, param in enumerate(self._optimised(model)):
            step = float(arrays[f"optimizer.{i}.step"])
            if step < 0 or step != int(step):
                raise ValueError(f"optimizer.{i}.step must be a whole number >= 0, got {step}")
            if np.any(arrays[f"optimizer.{i}.exp_avg_sq"] < 0):
                raise ValueError(f"optimizer.{i}.exp_avg_sq must be >= 0")
            if step > 0:
                state[i] = {
                    "step": torch.tensor(step, dtype=torch.float32),
                    **{
                        key: torch.as_tensor(arrays[f"optimizer.{i}.{key}"], dtype=param.dtype)
                        for key in ("exp_avg", "exp_avg_sq")
                    },
                }
        model.policy.load_state_dict(weights, strict=True)
        optimizer = model.policy.optimizer.state_dict()
        optimizer["state"] = state
        model.policy.optimizer.load_state_dict(optimizer)
        model.num_timesteps = check_counter("num_timesteps", arrays["num_timesteps"])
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
        from stable_baselines3 import PPO
        from stable_baselines3.common.policies import ActorCriticPolicy

        try:
            model = PPO.load(path, device="cpu")
        except (ValueError, KeyError, OSError, EOFError, zipfile.BadZipFile) as err:
            raise AgentFileError(f"{path} is not a readable SB3 PPO file: {err}") from err
        if (
            model.policy_class is not ActorCriticPolicy
            or model.observation_space.shape != (SIZE,)
            or model.action_space.shape != (1,)
        ):
            raise AgentFileError(
                f"{path} holds a {model.policy_class.__name__} on observations "
                f"{model.observation_space} and actions {model.action_space}, not an "
                f"MlpPolicy on ({SIZE},) observations and one steering action"
            )
        try:
            agent = cls(
                config or GameConfig(), role, n_envs=model.n_envs, ppo_kwargs=_sb3_ppo_kwargs(model)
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


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _check_value(owner: str, key: str, value: Any, rule: tuple[tuple[type, ...], bool]) -> None:
    types, nullable = rule
    if value is None and nullable:
        return
    ok = isinstance(value, types) and (bool in types or not isinstance(value, bool))
    if not ok or (isinstance(value, float) and not math.isfinite(value)):
        names = "/".join(t.__name__ for t in types) + (" or None" if nullable else "")
        raise ValueError(f"{owner}[{key!r}] must be {names}, got {value!r}")


def _widths(owner: str, value: Any) -> list[int]:
    if not isinstance(value, list | tuple) or len(value) > 16:
        raise ValueError(f"{owner} must be a list of at most 16 layer widths, got {value!r}")
    for width in value:
        if not _is_int(width) or not 1 <= width <= 4096:
            raise ValueError(f"{owner} widths must be integers in [1, 4096], got {width!r}")
    return [int(w) for w in value]


def _mlp_parameters(widths: list[int], out: int) -> int:
    sizes = [SIZE, *widths, out]
    return sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def _check_ppo_kwargs(kwargs: Any, n_envs: int) -> dict[str, Any]:
    """``ppo_kwargs`` checked (only ``PPO_KWARGS`` and ``policy_kwargs``, plain values, a
    bounded rollout and net) and made JSON: ``activation_fn`` by name."""
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"ppo_kwargs must be a dict, got {kwargs!r}")
    out: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key == "policy_kwargs":
            out[key] = _check_policy_kwargs(value)
        elif key in PPO_KWARGS:
            _check_value("ppo_kwargs", key, value, PPO_KWARGS[key])
            out[key] = value
        else:
            raise ValueError(
                f"unsupported ppo_kwargs key {key!r}; valid: {[*PPO_KWARGS, 'policy_kwargs']}"
            )
    for key in ("n_steps", "batch_size", "n_epochs"):
        if key in out and out[key] < 1:
            raise ValueError(f"ppo_kwargs[{key!r}] must be >= 1, got {out[key]}")
    n_steps = out.get("n_steps", _DEFAULT_KWARGS["n_steps"])
    if n_steps * n_envs > MAX_ROLLOUT:
        raise ValueError(f"n_envs * n_steps = {n_steps * n_envs} exceeds {MAX_ROLLOUT}")
    return out


def _check_policy_kwargs(value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"policy_kwargs must be a dict, got {value!r}")
    out: dict[str, Any] = {}
    for key, item in value.items():
        if key == "net_arch":
            if isinstance(item, Mapping):
                if set(item) != {"pi", "vf"}:
                    raise ValueError(f"net_arch as a dict has keys 'pi' and 'vf', got {item!r}")
                arch: Any = {k: _widths(f"net_arch[{k!r}]", item[k]) for k in ("pi", "vf")}
                pi, vf = arch["pi"], arch["vf"]
            else:
                arch = pi = vf = _widths("net_arch", item)
            if _mlp_parameters(pi, 1) + _mlp_parameters(vf, 1) > MAX_PARAMETERS:
                raise ValueError(f"net_arch {item!r} has more than {MAX_PARAMETERS} parameters")
            out[key] = arch
        elif key == "activation_fn":
            out[key] = _activation_name(item)
        elif key in POLICY_KWARGS:
            _check_value("policy_kwargs", key, item, POLICY_KWARGS[key])
            out[key] = item
        else:
            valid = ["net_arch", "activation_fn", *POLICY_KWARGS]
            raise ValueError(f"unsupported policy_kwargs key {key!r}; valid: {valid}")
    return out


def _activation_name(value: Any) -> str:
    if isinstance(value, str):
        if value not in ACTIVATIONS:
            raise ValueError(f"activation_fn must be one of {sorted(ACTIVATIONS)}, got {value!r}")
        return value
    import torch

    for name, attr in ACTIVATIONS.items():
        if value is getattr(torch.nn, attr):
            return name
    raise ValueError(
        f"activation_fn must be one of {sorted(ACTIVATIONS)} or its torch.nn class, got {value!r}"
    )


def _constant(value: Any) -> float | None:
    """A hyper-parameter that SB3 may hold as a schedule: its value if constant."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if callable(value) and value(1.0) == value(0.0) == value(0.5):
        return float(value(1.0))
    return None


def _sb3_ppo_kwargs(model: Any) -> dict[str, Any]:
    """The ``ppo_kwargs`` that rebuild a loaded SB3 ``PPO`` (``from_sb3_zip``)."""
    kwargs: dict[str, Any] = {
        key: getattr(model, key)
        for key in (
            "n_steps",
            "batch_size",
            "n_epochs",
            "gamma",
            "gae_lambda",
            "normalize_advantage",
            "ent_coef",
            "vf_coef",
            "max_grad_norm",
            "use_sde",
            "sde_sample_freq",
            "target_kl",
        )
    }
    for key in ("learning_rate", "clip_range"):
        value = _constant(getattr(model, key))
        if value is None:
            raise ValueError(f"{key} is a schedule, not a constant")
        kwargs[key] = value
    if model.clip_range_vf is not None:
        kwargs["clip_range_vf"] = _constant(model.clip_range_vf)
        if kwargs["clip_range_vf"] is None:
            raise ValueError("clip_range_vf is a schedule, not a constant")
    kwargs["policy_kwargs"] = dict(model.policy_kwargs)
    return kwargs
