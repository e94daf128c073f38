"""twocars: Givigi, Schwartz & Lu's (2010) pursuit-evasion game of two cars as a benchmark.

``import twocars`` registers ``twocars/PursuitEvasion-v0`` in PettingZoo's registry and the
single-agent views ``twocars/Pursuer-v0`` and ``twocars/Evader-v0`` in Gymnasium's, with
``max_episode_steps`` = 500 (the game's default ``max_cycles``) and vector entry points on
batched arenas (``twocars.vector``; ``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import pettingzoo

from twocars.aec import aec_env
from twocars.config import PRESETS, GameConfig, make_config
from twocars.env import PursuitEvasionEnv
from twocars.outcomes import OUTCOMES
from twocars.starts import NAMED_STARTS, PAPER_TEST_START

__version__ = "0.1.0"
__all__ = [
    "NAMED_STARTS",
    "OUTCOMES",
    "PAPER_TEST_START",
    "PRESETS",
    "GameConfig",
    "PursuitEvasionEnv",
    "env",
    "make_config",
    "parallel_env",
]


def parallel_env(**kwargs: Any) -> PursuitEvasionEnv:
    """The parallel env; keyword arguments as ``PursuitEvasionEnv`` (config fields,
    ``preset``, ``render_mode``, ``max_cycles``, ``start_filter``)."""
    return PursuitEvasionEnv(**kwargs)


def env(**kwargs: Any) -> Any:
    """The AEC env, through PettingZoo's ``parallel_to_aec`` (each action checked on its
    agent's turn: ``twocars.aec``)."""
    return aec_env(parallel_env(**kwargs))


def _register() -> None:
    registry = getattr(pettingzoo, "parallel_registry", None)  # PettingZoo >= 1.27
    if registry is not None and "twocars/PursuitEvasion-v0" not in registry:
        pettingzoo.register("parallel", "twocars/PursuitEvasion-v0", entry_point=parallel_env)
        pettingzoo.register("aec", "twocars/PursuitEvasion-v0", entry_point=env)
    # the game's own time limit: gymnasium.make's TimeLimit truncates at the same step
    steps = GameConfig().max_cycles
    for name in ("Pursuer", "Evader"):
        env_id = f"twocars/{name}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point=f"twocars.single_agent:{name}Env",
                vector_entry_point=f"twocars.vector:{name}VectorEnv",  # batched arenas
                max_episode_steps=steps,
            )


_register()
