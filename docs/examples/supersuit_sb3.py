"""SuperSuit + Stable-Baselines3: one shared PPO policy for every car (parameter sharing).

What it shows
-------------
SuperSuit's recipe for training a PettingZoo parallel env with SB3, on twocars unchanged:

* ``twocars.parallel_env(n_pursuers=3, n_evaders=2, finished_agents="keep")``: every car
  stays in ``env.agents`` until the whole game ends (a finished car gets a zero
  observation, zero reward and ignored actions), so the number of agents never changes
  and SuperSuit's ``black_death_v3`` wrapper is not needed;
* ``ss.pettingzoo_env_to_vec_env_v1(env)`` turns the game into a vector env with one slot
  per car (5 for 3v2), reset when the game ends;
* ``ss.concat_vec_envs_v1(vec, n, num_cpus=0, base_class="stable_baselines3")`` stacks
  ``n`` copies of the game into one SB3 ``VecEnv`` (``n x cars`` slots, in this process);
* SB3 ``PPO("MlpPolicy", vec)`` learns ONE network from every slot.

Parameter sharing here means one net for both roles: the pursuers and the evaders act
through the same weights, and so pursue and flee with one policy that has to tell its role
from its observation alone (twocars' observations are relative to the opponent and carry
no role flag). That is what SuperSuit's recipe does; for a policy per role see
``rllib_ppo.py`` (RLlib's ``policy_mapping_fn``).

Seeding: SB3's ``PPO(seed=...)`` calls the env's ``seed()``, which SuperSuit 3.11's
``ConcatVecEnv`` does not have, so the script seeds the games with ``reset(seed=...)``
and SB3's generators with ``set_random_seed``.

What SuperSuit's vector env drops: it ends every slot's episode with one ``done`` when the
game ends and sets no ``TimeLimit.truncated``, so SB3 treats a time out as terminal; and it
merges each game's last infos with the next game's reset infos, the reset's keys winning
(``outcome`` reads 0 at the end of every game); a five-line PettingZoo wrapper
(``FinalInfo``) keeps the final infos under a key of their own for the outcome tally.

Run it
------
From the repository root (needs ``pip install supersuit stable-baselines3``)::

    python docs/examples/supersuit_sb3.py                   # 3 pursuers v 2 evaders
    python docs/examples/supersuit_sb3.py --players 1v1 --timesteps 20000 --seed 1

``--timesteps`` counts agent steps (one per car and game step). It prints one line: the
games finished, the mean episode return per role and the cars' outcomes.
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict

import numpy as np
import supersuit as ss
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed

import twocars

PLAYERS = {"1v1": (1, 1), "3v2": (3, 2)}


class FinalInfo(BaseParallelWrapper):
    """On the game's last step, a copy of each car's info under ``info["final"]``.

    SuperSuit's vector env merges the infos of the step that ends the game with the next
    game's reset infos, the reset's keys winning: ``info["outcome"]`` would read 0
    (playing). A key the reset infos lack survives.
    """

    def step(self, actions):
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        if not self.env.agents:  # the game is over: every car's done flag is set
            for info in infos.values():
                info["final"] = dict(info)
        return obs, rewards, terminations, truncations, infos


class RoleTally(BaseCallback):
    """Per-role episode returns and per-car outcomes, from the slots' rewards and infos.

    Slot ``k`` of the concatenated env is car ``agents[k % len(agents)]`` of game copy
    ``k // len(agents)``; every slot of a game is done on the same step.
    """

    def __init__(self, agents: list[str]) -> None:
        super().__init__()
        self.agents = agents
        self.returns: dict[str, list[float]] = defaultdict(list)
        self.outcomes: Counter[str] = Counter()
        self.games = 0

    def _on_training_start(self) -> None:
        self._ret = np.zeros(self.training_env.num_envs)

    def _on_step(self) -> bool:
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        self._ret += rewards
        for k in np.flatnonzero(dones):
            role = self.agents[k % len(self.agents)].rsplit("_", 1)[0]
            self.returns[role].append(self._ret[k])
            self.outcomes[f"{role}:{twocars.OUTCOMES[infos[k]['final']['outcome']]}"] += 1
            self.games += k % len(self.agents) == 0
            self._ret[k] = 0.0
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="3v2")
    parser.add_argument("--timesteps", type=int, default=4096, help="agent steps to learn")
    parser.add_argument("--copies", type=int, default=2, help="games run side by side")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    n_pursuers, n_evaders = PLAYERS[args.players]
    env = twocars.parallel_env(n_pursuers=n_pursuers, n_evaders=n_evaders, finished_agents="keep")
    agents = list(env.possible_agents)
    env = FinalInfo(env)  # only for the outcome tally below
    vec = ss.pettingzoo_env_to_vec_env_v1(env)  # one slot per car
    vec = ss.concat_vec_envs_v1(vec, args.copies, num_cpus=0, base_class="stable_baselines3")

    # Seeding: PPO(seed=...) calls vec.seed(), which SuperSuit 3.11's ConcatVecEnv lacks
    # (AttributeError); seed the games through reset and SB3's generators by hand instead.
    vec.venv.reset(seed=args.seed)  # game copy i from seed + i; later resets follow on
    set_random_seed(args.seed)
    vec.action_space.seed(args.seed)
    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=64,  # per slot and update: 64 x copies x cars samples
        batch_size=64,
        n_epochs=2,
        verbose=0,
        device="cpu",
    )
    tally = RoleTally(agents)
    model.learn(total_timesteps=args.timesteps, callback=tally)
    vec.close()

    means = " ".join(f"{role}={np.mean(r):.3f}" for role, r in sorted(tally.returns.items()))
    outcomes = " ".join(f"{k}={v}" for k, v in sorted(tally.outcomes.items()))
    print(
        f"supersuit_sb3 {args.players}: slots={vec.num_envs} agent_steps={model.num_timesteps} "
        f"games={tally.games} mean_return: {means or 'none'} outcomes: {outcomes or 'none'}"
    )


if __name__ == "__main__":
    main()
