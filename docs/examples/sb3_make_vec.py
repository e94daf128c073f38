"""SB3 PPO for the pursuer on batched arenas, run on Gymnasium's vector entry point.

What it shows
-------------
``gymnasium.make_vec("twocars/Pursuer-v0", num_envs=N, vectorization_mode=
"vector_entry_point")`` gives N games in one pymunk space (``twocars.vector``): the learner
is each game's ``pursuer_0``, every other car follows twocars' scripted laws.

Stable-Baselines3 (2.9) does not take a Gymnasium ``VectorEnv``: its algorithms accept an
SB3 ``VecEnv`` or a single ``gymnasium.Env``, and anything else is wrapped as one env, so
``PPO("MlpPolicy", gymnasium.make_vec(...))`` raises ``ValueError: The environment is of
type <class 'twocars.vector.PursuerVectorEnv'>, not a Gymnasium environment`` (SB3 has no
adapter; its issue #1745 asks for one). A generic adapter is not exact either: SB3 wants a
finished game reset in the same step (last observation in ``terminal_observation``),
while Gymnasium's vector env resets it on the next step, ignoring that step's action.

So the script trains on ``twocars.sb3.BatchedVecEnv``, the SB3 ``VecEnv`` that the
project ships on the same batched arenas and scripted opponents, in SB3's conventions
(same-step reset, ``terminal_observation``, ``TimeLimit.truncated`` on a time out,
``scale=True``: observations divided by their bounds' half-widths); and then runs the
trained policy on the ``make_vec`` env, where ``model.predict`` takes the (N, 14) batch
of observations as it comes (scaled the same way), counting each finished game's
``infos["outcome"]`` (a code of ``twocars.OUTCOMES`` for every game on every step, 0 while
it plays: a game ended where the code is > 0).

Run it
------
From the repository root (needs ``pip install stable-baselines3``)::

    python docs/examples/sb3_make_vec.py                       # 1 pursuer v 1 evader
    python docs/examples/sb3_make_vec.py --players 3v2 --timesteps 50000 --seed 1

With ``--players 3v2`` the learner is ``pursuer_0`` of three pursuers, the others scripted.
It prints one line: the training episodes' mean return and the outcomes of the games
finished on the ``make_vec`` env.
"""

from __future__ import annotations

import argparse
from collections import Counter

import gymnasium
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import twocars
from twocars.config import make_config
from twocars.sb3 import BatchedVecEnv

PLAYERS = {"1v1": (1, 1), "2v1": (2, 1), "3v2": (3, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="1v1")
    parser.add_argument("--timesteps", type=int, default=4096, help="pursuer steps to learn")
    parser.add_argument("--num-envs", type=int, default=8, help="games side by side")
    parser.add_argument("--eval-steps", type=int, default=500, help="make_vec env steps")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    n_pursuers, n_evaders = PLAYERS[args.players]
    players = {"n_pursuers": n_pursuers, "n_evaders": n_evaders}

    # Training: an SB3 VecEnv on the batched arenas (SB3 cannot take the make_vec env).
    train = BatchedVecEnv(
        args.num_envs, config=make_config(**players), learner="pursuer_0", scale=True
    )
    train = VecMonitor(train)  # episode returns for model.ep_info_buffer
    model = PPO(
        "MlpPolicy",
        train,
        n_steps=128,  # x num_envs samples per update
        batch_size=256,
        n_epochs=4,
        seed=args.seed,
        verbose=0,
        device="cpu",
    )
    model.learn(total_timesteps=args.timesteps)
    train_return = (
        np.mean([e["r"] for e in model.ep_info_buffer]) if model.ep_info_buffer else np.nan
    )

    # The Gymnasium vector entry point: the same games, next-step autoreset.
    envs = gymnasium.make_vec(
        "twocars/Pursuer-v0",
        num_envs=args.num_envs,
        vectorization_mode="vector_entry_point",
        **players,
    )
    space = envs.single_observation_space  # BatchedVecEnv(scale=True)'s scaling
    centre, half = (space.high + space.low) / 2, (space.high - space.low) / 2
    obs, _ = envs.reset(seed=args.seed + 1)
    outcomes: Counter[str] = Counter()
    for _ in range(args.eval_steps):
        actions, _ = model.predict((obs - centre) / half, deterministic=True)
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        for code in infos["outcome"][infos["outcome"] > 0]:
            outcomes[twocars.OUTCOMES[code]] += 1
    envs.close()

    tally = " ".join(f"{k}={v}" for k, v in sorted(outcomes.items()))
    print(
        f"sb3_make_vec {args.players}: timesteps={model.num_timesteps} "
        f"train_return_mean(last {len(model.ep_info_buffer)} episodes)={train_return:.3f} "
        f"make_vec games={sum(outcomes.values())} outcomes: {tally or 'none'}"
    )


if __name__ == "__main__":
    main()
