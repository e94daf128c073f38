"""TorchRL multi-agent PPO on twocars: one policy for the pursuers, one for the evaders.

What it shows
-------------
The PettingZoo parallel env, unchanged, in TorchRL (0.11) the way TorchRL's multi-agent PPO
tutorial trains VMAS, with two competing groups instead of one team:

* ``torchrl.envs.PettingZooWrapper(twocars.parallel_env(..., finished_agents="keep"),
  return_state=True)`` groups the agents by name into ``"pursuer"`` and ``"evader"``
  (tensors of shape ``(n_agents, ...)`` under each group key) and adds the global
  ``"state"`` (``env.state()``: every car's x, y, heading, alive, then the target);
* ``finished_agents="keep"``: every car stays in ``env.agents`` until the game ends (a
  finished car gets a zero observation and reward), so the groups keep a fixed size and
  the wrapper's reset on the first done (``done_on_any``, its default for parallel envs)
  is the end of the game. With PettingZoo's default ``"remove"``, a 3v2 game would be cut
  short when its first car finishes (a capture, a car out of the arena) unless
  ``done_on_any=False, use_mask=True`` are passed;
* per group: a ``MultiAgentMLP`` policy (parameters shared within the group) with a
  ``TanhNormal`` on the steering range, a critic (IPPO: each agent's observation;
  ``--mappo``: the global state), a ``ClipPPOLoss`` with GAE on the group's keys;
* a ``Collector`` running both groups' policies, a replay buffer refilled each iteration.

Observations and the state are in px and rad: an ``ObservationNorm`` maps them to about
[-1, 1] with the spaces' bounds.

Run it
------
From the repository root (needs ``pip install torch torchrl``)::

    python docs/examples/torchrl_ippo.py                      # 1 pursuer v 1 evader
    python docs/examples/torchrl_ippo.py --players 3v2 --iterations 10 --seed 1 --mappo

It prints one line: games finished, each group's mean episode reward (summed over the
game, mean over the group's agents) and the capture rate (evaders captured / evaders).
"""

from __future__ import annotations

import argparse
import logging
import warnings

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import Compose, ObservationNorm, PettingZooWrapper, RewardSum, TransformedEnv
from torchrl.modules import MLP, MultiAgentMLP, ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import twocars

PLAYERS = {"1v1": (1, 1), "3v2": (3, 2)}
NET = {"depth": 2, "num_cells": 64, "activation_class": nn.Tanh}  # every MLP here
CAPTURED = twocars.OUTCOMES.index("captured")  # the info's outcome code


def make_env(n_pursuers: int, n_evaders: int, seed: int) -> TransformedEnv:
    env = PettingZooWrapper(
        twocars.parallel_env(n_pursuers=n_pursuers, n_evaders=n_evaders, finished_agents="keep"),
        return_state=True,
        seed=seed,
    )
    keys = [(group, "observation") for group in env.group_map] + ["state"]
    norms = []
    for key in keys:  # (x - centre) / half-width of the space's bounds
        space = env.observation_spec[key].space
        half = ((space.high - space.low) / 2).clamp_min(1.0)  # the fixed target: low == high
        norms.append(ObservationNorm((space.high + space.low) / 2, half, in_keys=[key]))
    reward_sum = RewardSum(  # (group, "episode_reward")
        in_keys=env.reward_keys, reset_keys=["_reset"] * len(env.group_map)
    )
    return TransformedEnv(env, Compose(*norms, reward_sum))


def make_agents(env: TransformedEnv, group: str, mappo: bool):
    """The group's policy (``ProbabilisticActor``) and critic."""
    n_agents = len(env.group_map[group])
    n_obs = env.observation_spec[group, "observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched[group, "action"]
    net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=n_obs,
            n_agent_outputs=2 * action_spec.shape[-1],
            n_agents=n_agents,
            centralised=False,  # each agent acts on its own observation
            share_params=True,  # one policy per group
            **NET,
        ),
        NormalParamExtractor(),  # -> loc, positive scale
    )
    policy = ProbabilisticActor(
        module=TensorDictModule(
            net, in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")]
        ),
        spec=action_spec,
        in_keys=[(group, "loc"), (group, "scale")],
        out_keys=[(group, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
        log_prob_key=(group, "sample_log_prob"),
    )
    if mappo:  # centralised critic: the global state -> one value per agent
        n_state = env.observation_spec["state"].shape[-1]
        critic_net = nn.Sequential(
            MLP(in_features=n_state, out_features=n_agents, **NET),
            nn.Unflatten(-1, (n_agents, 1)),
        )
        critic = TensorDictModule(critic_net, in_keys=["state"], out_keys=[(group, "state_value")])
    else:  # independent critics on each agent's own observation
        critic_net = MultiAgentMLP(
            n_agent_inputs=n_obs,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralised=False,
            share_params=True,
            **NET,
        )
        critic = TensorDictModule(
            critic_net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")]
        )
    return policy, critic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="1v1")
    parser.add_argument("--iterations", type=int, default=2, help="collect + train rounds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=500, help="env steps per iteration")
    parser.add_argument("--mappo", action="store_true", help="critics on the global state")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    torch.manual_seed(args.seed)

    env = make_env(*PLAYERS[args.players], seed=args.seed)
    groups = list(env.group_map)  # ["pursuer", "evader"]
    policies, losses = {}, {}
    for group in groups:
        policies[group], critic = make_agents(env, group, args.mappo)
        loss = ClipPPOLoss(
            policies[group], critic, clip_epsilon=0.2, entropy_coeff=1e-3, normalize_advantage=False
        )
        loss.set_keys(
            reward=(group, "reward"),
            action=(group, "action"),
            sample_log_prob=(group, "sample_log_prob"),
            value=(group, "state_value"),
            advantage=(group, "advantage"),
            value_target=(group, "value_target"),
            done=(group, "done"),
            terminated=(group, "terminated"),
        )
        loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
        losses[group] = loss
    params = list(nn.ModuleList(losses.values()).parameters())
    optimizer = torch.optim.Adam(params, lr=3e-4)

    collector = Collector(
        env,
        TensorDictSequential(*policies.values()),
        frames_per_batch=args.frames,
        total_frames=args.frames * args.iterations,
    )
    minibatch = max(1, args.frames // 4)
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(args.frames),
        sampler=SamplerWithoutReplacement(),
        batch_size=minibatch,
    )

    games = evaders = captured = 0
    episode_rewards = {g: [] for g in groups}
    for data in collector:
        with torch.no_grad():  # GAE: (group, "advantage"), (group, "value_target")
            for loss in losses.values():
                loss.value_estimator(
                    data,
                    params=loss.critic_network_params,
                    target_params=loss.target_critic_network_params,
                )
        buffer.extend(data.reshape(-1))
        for _ in range(4):  # epochs
            for _ in range(args.frames // minibatch):
                batch = buffer.sample()
                total = 0
                for loss in losses.values():  # both groups learn from the same steps
                    values = loss(batch)
                    total = total + (
                        values["loss_objective"] + values["loss_critic"] + values["loss_entropy"]
                    )
                total.backward()
                nn.utils.clip_grad_norm_(params, 1.0)
                optimizer.step()
                optimizer.zero_grad()
        collector.update_policy_weights_()

        done = data["next", "done"].squeeze(-1)  # (frames,): a game ended at this step
        games += int(done.sum())
        for group in groups:
            episode_rewards[group] += (
                data["next", group, "episode_reward"][done].mean(-2)[:, 0].tolist()
            )
        outcome = data["next", "evader", "info", "outcome"][done]  # (games, n_evaders)
        evaders += outcome.numel()
        captured += int((outcome == CAPTURED).sum())
    collector.shutdown()

    means = " ".join(
        f"{g}_reward={sum(r) / len(r):.3f}" if r else f"{g}_reward=nan"
        for g, r in episode_rewards.items()
    )
    rate = captured / evaders if evaders else float("nan")
    print(
        f"torchrl_ippo {args.players}{' mappo' if args.mappo else ''}: "
        f"iterations={args.iterations} frames={args.frames * args.iterations} "
        f"games={games} {means} capture_rate={rate:.3f}"
    )


if __name__ == "__main__":
    main()
