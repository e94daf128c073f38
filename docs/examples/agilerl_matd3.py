"""AgileRL MATD3 on twocars: every pursuer and evader learns with continuous steering.

What it shows
-------------
The PettingZoo parallel env, unchanged, in AgileRL's multi-agent off-policy recipe (AgileRL
2.58, as in its "Speaker-Listener with MATD3" tutorial, without the evolutionary HPO):

* ``agilerl.vector.pz_async_vec_env.AsyncPettingZooVecEnv`` runs ``--envs`` copies of
  ``twocars.parallel_env(...)`` in subprocesses (it resets a copy when all its agents are
  done);
* one ``MATD3`` over ``env.agents`` with their ``Box(-1, 1, (1,))`` steering; AgileRL groups
  the agents by the prefix of their names, so ``pursuer_*`` share one actor, ``evader_*``
  another, and the critics are centralised;
* the tutorial's loop: ``agent.get_action(obs, infos)``, ``env.step(action)``, a
  ``MultiAgentTransition`` added to a ``ReplayBuffer``, ``agent.learn(memory.sample(...))``
  every ``learn_step`` steps, and ``agent.test(env)`` at the end.

The env keeps PettingZoo's default ``finished_agents="remove"``: a captured evader leaves
``env.agents``; the vector env fills its slots with NaN placeholders, AgileRL masks them
out when learning, keeps sending an action for it, and twocars ignores actions for agents
that have finished.

Run it
------
From the repository root (needs ``pip install agilerl peft``: AgileRL 2.58 imports ``peft``
whatever the algorithm, without requiring it)::

    python docs/examples/agilerl_matd3.py                 # 1 pursuer v 1 evader
    python docs/examples/agilerl_matd3.py --players 3v2 --iterations 500 --seed 1

It prints one line: the env steps, finished episodes, gradient updates, the mean training
score of finished episodes (summed over agents) and the test fitness.
"""

from __future__ import annotations

import argparse
from functools import partial

PLAYERS = {"1v1": (1, 1), "3v2": (3, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="1v1")
    parser.add_argument("--iterations", type=int, default=200, help="vector env steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=2, help="env copies (subprocesses)")
    args = parser.parse_args()

    import numpy as np
    import torch
    from agilerl.algorithms import MATD3
    from agilerl.components.data import MultiAgentTransition
    from agilerl.components.replay_buffer import ReplayBuffer
    from agilerl.vector.pz_async_vec_env import AsyncPettingZooVecEnv

    import twocars

    n_p, n_e = PLAYERS[args.players]
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    make_env = partial(twocars.parallel_env, n_pursuers=n_p, n_evaders=n_e)
    env = AsyncPettingZooVecEnv([make_env for _ in range(args.envs)])

    agent = MATD3(
        observation_spaces=[env.single_observation_space(a) for a in env.agents],
        action_spaces=[env.single_action_space(a) for a in env.agents],
        agent_ids=env.agents,
        net_config={
            "latent_dim": 64,
            "encoder_config": {"hidden_size": [64]},
            "head_config": {"hidden_size": [64]},
        },
        batch_size=64,
        lr_actor=1e-4,
        lr_critic=1e-3,
        gamma=0.95,
        learn_step=20,
        tau=0.01,
        policy_freq=2,
        vect_noise_dim=args.envs,  # one exploration-noise process per env copy
    )
    memory = ReplayBuffer(max_size=100_000)

    agent.set_training_mode(True)
    obs, info = env.reset(seed=args.seed)
    scores, finished = np.zeros(args.envs), []
    learn_every, updates = max(1, agent.learn_step // args.envs), 0
    for step in range(args.iterations):
        action, raw_action = agent.get_action(obs=obs, infos=info)
        next_obs, reward, termination, truncation, info = env.step(action)
        # a finished agent's reward is a NaN placeholder
        scores += np.nansum(np.array(list(reward.values())), axis=0)

        transition = MultiAgentTransition(
            obs=obs, action=raw_action, reward=reward, next_obs=next_obs, done=termination
        ).to_tensordict()
        transition.batch_size = [args.envs]
        memory.add(transition)
        if step % learn_every == 0 and len(memory) >= agent.batch_size:
            agent.learn(memory.sample(agent.batch_size))
            updates += 1
        obs = next_obs

        term = np.array(list(termination.values())).T  # (envs, agents), NaN: finished before
        trunc = np.array(list(truncation.values())).T
        ended = [
            i for i in range(args.envs) if np.all(np.isnan(term[i]) | (term[i] + trunc[i] > 0))
        ]
        for i in ended:  # the copy's game is over: the vector env has reset it
            finished.append(scores[i])
            scores[i] = 0.0
        agent.reset_action_noise(ended)

    fitness = agent.test(env, max_steps=None, loop=1)
    env.close()
    mean_score = float(np.mean(finished)) if finished else float("nan")
    print(
        f"agilerl_matd3 {args.players}: env_steps={args.iterations * args.envs} "
        f"episodes={len(finished)} updates={updates} mean_score={mean_score:.3f} "
        f"test_fitness={float(fitness):.3f}"
    )


if __name__ == "__main__":
    main()
