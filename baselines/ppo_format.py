"""What a PPO agent file holds besides its header's scaffolding: the hyper-parameters
(``ppo_kwargs``, checked to be plain JSON SB3 accepts, with a bounded rollout and net) and
the model as plain arrays (the policy's ``state_dict``, Adam's moments, the step counter),
written and read back without pickle; and SB3's own zips, read only when trusted.
"""

from __future__ import annotations

import itertools
import math
import os
import zipfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.base import AgentFileError, ArraySpec, check_counter
from twocars.observation import NAMES, SIZE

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
DEFAULT_KWARGS = {
    "n_steps": 256,
    "batch_size": 256,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "verbose": 0,
}


def is_int(value: Any) -> bool:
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
        if not is_int(width) or not 1 <= width <= 4096:
            raise ValueError(f"{owner} widths must be integers in [1, 4096], got {width!r}")
    return [int(w) for w in value]


def _mlp_parameters(widths: list[int], out: int) -> int:
    sizes = [SIZE, *widths, out]
    return sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def check_ppo_kwargs(kwargs: Any, n_envs: int) -> dict[str, Any]:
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
    n_steps = out.get("n_steps", DEFAULT_KWARGS["n_steps"])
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


def sb3_ppo_kwargs(model: Any) -> dict[str, Any]:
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


def sb3_kwargs(ppo_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The arguments of SB3's ``PPO``: the defaults, then checked ``ppo_kwargs`` resolved
    (``activation_fn`` from its name to the torch class)."""
    kwargs = {**DEFAULT_KWARGS, **ppo_kwargs}
    policy = dict(kwargs.get("policy_kwargs", {}))
    if "activation_fn" in policy:
        import torch

        policy["activation_fn"] = getattr(torch.nn, ACTIVATIONS[policy["activation_fn"]])
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = policy
    return kwargs


def optimised(model: Any) -> list[Any]:
    """The optimiser's parameters, in the order of its ``state_dict``'s indices."""
    return [q for group in model.policy.optimizer.param_groups for q in group["params"]]


def model_specs(model: Any) -> dict[str, ArraySpec]:
    """The arrays of ``model``: the policy's tensors, Adam's state per parameter and the
    step counter (``num_timesteps``)."""
    specs: dict[str, ArraySpec] = {
        f"policy.{k}": (tuple(v.shape), "f") for k, v in model.policy.state_dict().items()
    }
    for i, param in enumerate(optimised(model)):
        specs[f"optimizer.{i}.step"] = ((), "f")
        specs[f"optimizer.{i}.exp_avg"] = (tuple(param.shape), "f")
        specs[f"optimizer.{i}.exp_avg_sq"] = (tuple(param.shape), "f")
    specs["num_timesteps"] = ((), "iu")
    return specs


def model_arrays(model: Any) -> dict[str, np.ndarray]:
    """``model`` as the plain arrays of ``model_specs``."""
    out = {
        f"policy.{k}": v.detach().cpu().numpy().copy() for k, v in model.policy.state_dict().items()
    }
    state = model.policy.optimizer.state
    for i, param in enumerate(optimised(model)):
        moments = state.get(param, {})
        out[f"optimizer.{i}.step"] = np.array(float(moments.get("step", 0.0)))
        for key in ("exp_avg", "exp_avg_sq"):
            value = moments.get(key)
            out[f"optimizer.{i}.{key}"] = (
                np.zeros(tuple(param.shape), np.float32)
                if value is None
                else value.detach().cpu().numpy().copy()
            )
    out["num_timesteps"] = np.array(int(model.num_timesteps), np.int64)
    return out


def load_model_arrays(model: Any, arrays: Mapping[str, np.ndarray]) -> None:
    """The weights of ``arrays`` (checked: names and shapes those of ``model_specs``) into
    ``model``'s net, Adam's moments into its optimiser (so training can go on)."""
    import torch

    blank = model.policy.state_dict()
    weights = {k: torch.as_tensor(arrays[f"policy.{k}"], dtype=v.dtype) for k, v in blank.items()}
    state: dict[int, dict[str, Any]] = {}
    for i, param in enumerate(optimised(model)):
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


def read_sb3_zip(path: str | os.PathLike[str]) -> Any:
    """The SB3 ``PPO`` of a zip made by ``model.save`` (cloudpickle: only for a file you
    trust), checked to be an MlpPolicy on the observation and one steering action."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    try:
        model = PPO.load(os.fspath(path), device="cpu")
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
    return model


def check_spans(spans: Any) -> dict[str, float]:
    """``obs_spans`` checked: observation names (``twocars.observation.NAMES``) to finite
    half-widths > 0."""
    if not isinstance(spans, Mapping):
        raise ValueError(
            f"obs_spans must be a dict of observation name -> half-width, got {spans!r}"
        )
    out: dict[str, float] = {}
    for name, value in spans.items():
        if name not in NAMES:
            raise ValueError(f"obs_spans: unknown observation {name!r}; valid: {list(NAMES)}")
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not np.isfinite(value) or value <= 0:
            raise ValueError(f"obs_spans[{name!r}] must be a number > 0, got {value!r}")
        out[str(name)] = float(value)
    return out
