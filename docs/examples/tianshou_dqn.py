"""Tianshou DQN on twocars: the pursuers learn with one shared DQN, the evaders steer at random.

What it shows
-------------
The env, unchanged, in Tianshou's multi-agent recipe (Tianshou 2.1, as in its tic-tac-toe
example ``test/pettingzoo/tic_tac_toe.py``):

* ``twocars.wrappers.DiscreteSteering(twocars.env(...), n)`` gives every car of the
  turn-based (AEC) env ``Discrete(n)`` steering, and ``tianshou.env.PettingZooEnv`` wraps
  that (it adds an all-True action mask for the discrete actions);
* ``finished_agents="keep"``: a captured evader stays in ``agents`` until the game ends, so
  the whole game is one Tianshou episode (with PettingZoo's usual ``"remove"`` the first
  finished car's done flag would end Tianshou's episode);
* ``MultiAgentOffPolicyAlgorithm`` maps every ``pursuer_i`` to one ``DQN`` (shared
  parameters) and every ``evader_j`` to ``MARLRandomDiscreteMaskedOffPolicyAlgorithm``;
* a ``Collector`` with a ``VectorReplayBuffer`` over ``DummyVectorEnv`` copies, and
  ``run_training(OffPolicyTrainerParams(...))`` for ``--iterations`` epochs, the episode
  return reduced to the pursuers' mean (``multi_agent_return_reduction``).

One Tianshou step is one car's turn, so an epoch of ``--epoch-steps`` steps is
``--epoch-steps / (P + E)`` game steps.

Run it
------
From the repository root (needs ``pip install tianshou``)::

    python docs/examples/tianshou_dqn.py                 # 1 pursuer v 1 evader
    python docs/examples/tianshou_dqn.py --players 3v2 --iterations 3 --seed 1

It prints one line: the steps, episodes and the pursuers' mean episode return, in training
and in the last test.
"""

from __future__ import annotations

import argparse

PLAYERS = {"1v1": (1, 1), "3v2": (3, 2)}


def make_env(n_pursuers: int, n_evaders: int, levels: int):
    """A Tianshou ``PettingZooEnv`` on twocars with ``Discrete(levels)`` steering."""
    from tianshou.env import PettingZooEnv

    import twocars
    from twocars.wrappers import DiscreteSteering

    aec = twocars.env(n_pursuers=n_pursuers, n_evaders=n_evaders, finished_agents="keep")
    return PettingZooEnv(DiscreteSteering(aec, levels))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="1v1")
    parser.add_argument("--iterations", type=int, default=2, help="training epochs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epoch-steps", type=int, default=500, help="env steps per epoch")
    parser.add_argument("--levels", type=int, default=5, help="discrete steering values")
    parser.add_argument("--envs", type=int, default=2, help="training and test env copies")
    args = parser.parse_args()

    import logging

    import numpy as np
    import torch
    from tianshou.algorithm import (
        DQN,
        MARLRandomDiscreteMaskedOffPolicyAlgorithm,
        MultiAgentOffPolicyAlgorithm,
    )
    from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, CollectStats, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.trainer import OffPolicyTrainerParams
    from tianshou.utils.net.common import Net

    # Tianshou's stats warn on every multi-agent (2-D) episode return; the trainer reduces them
    logging.getLogger("tianshou.data.stats").setLevel(logging.ERROR)
    n_p, n_e = PLAYERS[args.players]

    def factory():
        return make_env(n_p, n_e, args.levels)

    env = factory()
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    train_envs = DummyVectorEnv([factory] * args.envs)
    test_envs = DummyVectorEnv([factory] * args.envs)
    train_envs.seed(args.seed)
    test_envs.seed(args.seed + 1000)

    net = Net(
        state_shape=env.observation_space.shape,
        action_shape=env.action_space.n,
        hidden_sizes=[64, 64],
    )
    pursuer = DQN(
        policy=DiscreteQLearningPolicy(
            model=net, action_space=env.action_space, eps_training=0.1, eps_inference=0.05
        ),
        optim=AdamOptimizerFactory(lr=1e-3),
        gamma=0.99,
        n_step_return_horizon=1,
        target_update_freq=100,
    )
    evader = MARLRandomDiscreteMaskedOffPolicyAlgorithm(action_space=env.action_space)
    algorithms = [pursuer if a.startswith("pursuer") else evader for a in env.agents]
    marl = MultiAgentOffPolicyAlgorithm(algorithms=algorithms, env=env)
    pursuers = [env.agent_idx[a] for a in env.agents if a.startswith("pursuer")]

    train_collector = Collector[CollectStats](
        marl, train_envs, VectorReplayBuffer(20_000, len(train_envs)), exploration_noise=True
    )
    test_collector = Collector[CollectStats](marl, test_envs, exploration_noise=True)
    train_collector.reset()
    train_collector.collect(n_step=64 * len(train_envs), random=True)

    result = marl.run_training(
        OffPolicyTrainerParams(
            training_collector=train_collector,
            test_collector=test_collector,
            max_epochs=args.iterations,
            epoch_num_steps=args.epoch_steps,
            collection_step_num_env_steps=10,
            test_step_num_episodes=args.envs,
            batch_size=64,
            update_step_num_gradient_steps_per_sample=0.1,
            multi_agent_return_reduction=lambda rews: rews[:, pursuers].mean(axis=1),
            show_progress=False,
            verbose=False,
        )
    )
    test = test_collector.collect(n_episode=args.envs, reset_before_collect=True)
    print(
        f"tianshou_dqn {args.players}: epochs={args.iterations} "
        f"train_steps={result.train_step} train_episodes={result.train_episode} "
        f"gradient_steps={result.update_step} best_test_return={result.best_reward:.3f} "
        f"test_episodes={test.n_collected_episodes} "
        f"test_pursuer_return={test.returns[:, pursuers].mean():.3f}"
    )


if __name__ == "__main__":
    main()
