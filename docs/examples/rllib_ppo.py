"""RLlib multi-agent PPO on twocars: one policy for the pursuers, one for the evaders.

What it shows
-------------
The PettingZoo parallel env, unchanged, in RLlib's new API stack (RLModule, Learner,
EnvRunner; RLlib >= 2.10, here 2.61):

* ``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv`` wraps
  ``twocars.parallel_env(..., finished_agents="keep")`` and
  ``ray.tune.registry.register_env`` names it. RLlib's wrapper ends an episode only when
  every returned flag is terminated, or every one truncated; with ``"keep"`` every car
  stays until the game ends and then all get the same flag (truncated on a time out,
  else terminated). With the default ``"remove"``, an N-player game whose last step
  terminates one car and truncates the others would not end for RLlib;
* ``PPOConfig().environment(...).multi_agent(policies={"pursuer", "evader"},
  policy_mapping_fn=...)`` maps every ``pursuer_i`` to the module ``"pursuer"`` and every
  ``evader_j`` to ``"evader"`` (parameter sharing within a role, two roles learning
  against each other);
* ``num_env_runners=0`` samples in the driver process (no worker actors), with a small
  train batch so that a few ``algo.train()`` iterations take seconds;
* ``env.render()`` through the wrapper once, on a ``render_mode="rgb_array"`` env: the
  wrapper calls ``par_env.render(self.render_mode)`` with one positional argument, which
  twocars' ``render`` accepts and ignores.

A finished car (captured, at the target, out of the arena) then sees a zero observation
and gets zero reward until the game ends.

Run it
------
From the repository root (needs RLlib, and pygame-ce for the frame)::

    python docs/examples/rllib_ppo.py                    # 2 pursuers v 1 evader
    python docs/examples/rllib_ppo.py --players 3v2 --iterations 5 --seed 1

RLlib 2.61's ``ray[rllib]`` extra pins ``gymnasium==1.2.2``; to keep a newer Gymnasium
install ``ray`` and the extra's other packages (``dm-tree lz4 ormsgpack pandas pyarrow
tensorboardX``): this script runs so with Gymnasium 1.4.

It prints one line: the last iteration's mean episode return per module (summed over that
module's agents in an episode) and per agent.
"""

from __future__ import annotations

import argparse
import math
import os
import warnings

from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

import twocars

PLAYERS = {"1v1": (1, 1), "2v1": (2, 1), "3v2": (3, 2)}


def make_env(env_config: dict) -> ParallelPettingZooEnv:
    """The env creator RLlib calls (once per env copy) with the ``env_config`` dict."""
    return ParallelPettingZooEnv(twocars.parallel_env(**env_config, finished_agents="keep"))


def role(agent_id: str, episode=None, **kwargs) -> str:
    """``pursuer_0`` -> ``"pursuer"``, ``evader_1`` -> ``"evader"``."""
    return agent_id.rsplit("_", 1)[0]


def render_once(env_config: dict, seed: int) -> tuple[int, ...] | None:
    """One ``rgb_array`` frame through RLlib's wrapper (None without pygame-ce)."""
    try:
        import pygame  # noqa: F401
    except ImportError:
        return None
    env = make_env({**env_config, "render_mode": "rgb_array"})
    env.reset(seed=seed)
    env.step({a: env.action_space[a].sample() for a in env.par_env.agents})
    frame = env.render()  # -> par_env.render(None): one positional argument
    env.close()
    return None if frame is None else tuple(frame.shape)


def _fmt(values: dict) -> str:
    return " ".join(f"{k}={v:.3f}" for k, v in sorted(values.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="2v1")
    parser.add_argument("--iterations", type=int, default=2, help="algo.train() calls")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=512, help="env steps per iteration")
    parser.add_argument("--max-cycles", type=int, default=None, help="steps to the time out")
    args = parser.parse_args()

    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    n_pursuers, n_evaders = PLAYERS[args.players]
    env_config = {"n_pursuers": n_pursuers, "n_evaders": n_evaders}
    if args.max_cycles is not None:
        env_config["max_cycles"] = args.max_cycles
    register_env("twocars", make_env)

    config = (
        PPOConfig()
        .environment("twocars", env_config=env_config)
        .multi_agent(policies={"pursuer", "evader"}, policy_mapping_fn=role)
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=args.batch,
            minibatch_size=min(128, args.batch),
            num_epochs=2,
            lr=3e-4,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
        .debugging(seed=args.seed, log_level="ERROR")
        .reporting(metrics_num_episodes_for_smoothing=20)
    )
    algo = config.build_algo()
    frame = render_once(env_config, args.seed)
    try:
        for _ in range(args.iterations):
            result = algo.train()
    finally:
        algo.stop()

    runners = result["env_runners"]
    modules = runners.get("module_episode_returns_mean", {})
    agents = runners.get("agent_episode_returns_mean", {})
    episodes = runners.get("num_episodes_lifetime", runners.get("num_episodes", 0))
    ret = runners.get("episode_return_mean", math.nan)
    print(
        f"rllib_ppo {args.players}: iterations={args.iterations} "
        f"env_steps={runners.get('num_env_steps_sampled_lifetime', '?')} "
        f"episodes={episodes} episode_return_mean={ret:.3f} "
        f"modules: {_fmt(modules)} agents: {_fmt(agents)} frame={frame}"
    )


if __name__ == "__main__":
    main()
