"""Plain Stable-Baselines3 on the Gymnasium view, measured on the paper's held-out starts.

What a newcomer would type, nothing tuned::

    env = make_vec_env("twocars/Pursuer-v0", n_envs=8, env_kwargs={"normalize": True})
    model = PPO("MlpPolicy", env, seed=0).learn(300_000)

then evaluated, greedy, on ``paper_1v1``'s evaluation starts (capturable, seeded, never
used in training: the view trains from its own sampler's starts), beside pure pursuit on
the same starts::

    python -m benchmarks.plain_sb3                   # 300k steps, seed 0
    python -m benchmarks.plain_sb3 --steps 100000 --seed 1 --n-eval 100

Prints one JSON line: the capture rates, PPO's mean time ratio against the optimal solver,
the steps, and the training wall-clock. Needs stable-baselines3 (``twocars[rl]``).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from agents.registry import make_agent
from benchmarks.evaluate import play, summarise, time_ratios
from benchmarks.runner import EVAL_SEED, start_set
from benchmarks.scenarios import get_scenario
from twocars.observation import Normalizer


class SB3Policy:
    """A trained SB3 model as a policy on raw observations: mapped as ``normalize=True``
    maps them, greedy; ``batch`` acts on many rows at once."""

    def __init__(self, model: Any, normalize: Normalizer) -> None:
        self.model, self.normalize = model, normalize

    def batch(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(self.normalize(np.asarray(obs)), deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64).reshape(len(obs)), -1.0, 1.0)

    def __call__(self, obs: np.ndarray) -> float:
        return float(self.batch(np.asarray(obs)[None])[0])


def measure(steps: int = 300_000, seed: int = 0, n_eval: int = 200) -> dict[str, Any]:
    """Train plain PPO on ``twocars/Pursuer-v0`` (8 envs, ``normalize=True``) for ``steps``
    and evaluate it and pure pursuit on ``paper_1v1``'s first ``n_eval`` evaluation starts."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import twocars  # noqa: F401 - registers the Gymnasium ids

    torch.set_num_threads(1)
    env = make_vec_env("twocars/Pursuer-v0", n_envs=8, seed=seed, env_kwargs={"normalize": True})
    t0 = time.perf_counter()
    model = PPO("MlpPolicy", env, seed=seed, device="cpu").learn(steps)
    wall = time.perf_counter() - t0
    scenario = get_scenario("paper_1v1")
    config = scenario.config()
    starts = start_set(scenario.name, "eval", EVAL_SEED, n_eval)
    opponents = scenario.fixed_opponents(config, 20_000)
    ppo = play(config, {**opponents, "pursuer_0": SB3Policy(model, Normalizer.of(config))}, starts)
    pure = play(config, {**opponents, "pursuer_0": make_agent("pure_pursuit", config)}, starts)
    ratios = time_ratios(ppo, scenario.reference_times(starts) or [])
    return {
        "steps": steps,
        "seed": seed,
        "n_eval": n_eval,
        "ppo_capture_rate": summarise(ppo, ["evader_0"])["capture_rate"],
        "pure_pursuit_capture_rate": summarise(pure, ["evader_0"])["capture_rate"],
        "ppo_mean_time_ratio": float(np.mean(ratios)) if ratios else float("nan"),
        "train_wall_time_s": wall,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.plain_sb3",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--steps", type=int, default=300_000, help="PPO's total timesteps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-eval", type=int, default=200, help="evaluation starts")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.n_eval < 1:
        parser.error("--steps and --n-eval must be >= 1")
    result = measure(args.steps, args.seed, args.n_eval)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
