"""BenchMARL IPPO on twocars: twocars as a BenchMARL task, the pursuers and evaders as groups.

What it shows
-------------
How to add twocars to BenchMARL (1.5) as a new PettingZoo task, without a yaml file or a
change to BenchMARL, and run an IPPO ``Experiment`` on it:

* ``TwoCarsClass`` (a ``TaskClass``, here a ``PettingZooClass`` for its spec methods) builds
  ``torchrl.envs.PettingZooWrapper(twocars.parallel_env(**config, finished_agents="keep"),
  return_state=True)``; BenchMARL groups the agents as the wrapper does, into ``"pursuer"``
  and ``"evader"``, and trains one policy per group (parameters shared within a group).
  ``finished_agents="keep"`` keeps the groups' size fixed until the game ends (a finished
  car gets a zero observation and reward), so the wrapper's reset on the first done is the
  end of the game. Discrete actions (``--discrete``) come from
  ``twocars.wrappers.DiscreteSteering``;
* ``TwoCarsTask`` (a ``Task`` enum) names it, and ``get_task(config={...})`` passes the
  env's keywords (``n_pursuers``, ``n_evaders``, ``max_cycles``, ...);
* ``Experiment(task, IppoConfig, MlpConfig, seed, ExperimentConfig)`` on the CPU with no
  logger (``loggers=[]``, no evaluation, no checkpoints, its folder in a temporary
  directory); ``--mappo`` uses MAPPO instead, whose critic reads ``env.state()``;
* a ``Callback`` that reads each collected batch's final infos for the capture rate.

Run it
------
From the repository root (needs ``pip install torch benchmarl``)::

    python docs/examples/benchmarl_ippo.py                      # 1 pursuer v 1 evader
    python docs/examples/benchmarl_ippo.py --players 3v2 --iterations 10 --seed 1

It prints one line: games finished, each group's mean episode reward (summed over the
game, mean over the group's agents) and the capture rate (evaders captured / evaders).
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import warnings

from benchmarl.algorithms import IppoConfig, MappoConfig
from benchmarl.environments import PettingZooClass, Task
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from torchrl.envs import PettingZooWrapper

import twocars
from twocars.wrappers import DiscreteSteering

PLAYERS = {"1v1": (1, 1), "3v2": (3, 2)}
CAPTURED = twocars.OUTCOMES.index("captured")  # the info's outcome code


class TwoCarsClass(PettingZooClass):
    """twocars' parallel env for BenchMARL; ``self.config`` holds ``parallel_env``'s keywords."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        config = dict(self.config)

        def make():
            env = twocars.parallel_env(**config, finished_agents="keep")
            if not continuous_actions:
                env = DiscreteSteering(env, 5)  # Discrete(5) steering levels
            return PettingZooWrapper(env, return_state=True, seed=seed, device=device)

        return make  # not vectorised: BenchMARL runs num_envs of them in a SerialEnv

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:
        return True

    def has_render(self, env) -> bool:
        return False

    def max_steps(self, env) -> int:
        return twocars.make_config(**self.config).max_cycles

    @staticmethod
    def env_name() -> str:
        return "twocars"


class TwoCarsTask(Task):
    """twocars' tasks: one, configured through ``get_task(config=...)``."""

    PURSUIT_EVASION = None

    @staticmethod
    def associated_class():
        return TwoCarsClass


class Outcomes(Callback):
    """Counts finished games, captured evaders and episode rewards in every collected batch."""

    def __init__(self):
        super().__init__()
        self.games = self.evaders = self.captured = 0
        self.rewards = {}

    def on_batch_collected(self, batch):
        done = batch["next", "done"].squeeze(-1)  # (envs, steps)
        self.games += int(done.sum())
        outcome = batch["next", "evader", "info", "outcome"][done]  # (games, n_evaders)
        self.evaders += outcome.numel()
        self.captured += int((outcome == CAPTURED).sum())
        for group in self.experiment.group_map:  # RewardSum's (group, "episode_reward")
            reward = batch["next", group, "episode_reward"][done].mean(-2)[:, 0]
            self.rewards.setdefault(group, []).extend(reward.tolist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--players", choices=sorted(PLAYERS), default="1v1")
    parser.add_argument("--iterations", type=int, default=2, help="collect + train rounds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=500, help="env steps per iteration")
    parser.add_argument("--mappo", action="store_true", help="MAPPO: critics on the state")
    parser.add_argument("--discrete", action="store_true", help="Discrete(5) steering")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    n_pursuers, n_evaders = PLAYERS[args.players]
    task = TwoCarsTask.PURSUIT_EVASION.get_task(
        config={"n_pursuers": n_pursuers, "n_evaders": n_evaders}
    )
    algorithm = (MappoConfig if args.mappo else IppoConfig).get_from_yaml()

    config = ExperimentConfig.get_from_yaml()  # BenchMARL's defaults, then a short CPU run
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.max_n_iters, config.max_n_frames = args.iterations, None
    config.on_policy_collected_frames_per_batch = args.frames
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters = 4
    config.on_policy_minibatch_size = max(1, args.frames // 4)
    config.lr = 3e-4
    config.prefer_continuous_actions = not args.discrete
    config.evaluation = config.render = False
    config.loggers, config.create_json = [], False
    config.checkpoint_interval, config.checkpoint_at_end = 0, False

    outcomes = Outcomes()
    with tempfile.TemporaryDirectory() as folder:
        config.save_folder = folder
        experiment = Experiment(
            task=task,
            algorithm_config=algorithm,
            model_config=MlpConfig.get_from_yaml(),
            critic_model_config=MlpConfig.get_from_yaml(),
            seed=args.seed,
            config=config,
            callbacks=[outcomes],
        )
        experiment.run()

    means = " ".join(
        f"{g}_reward={sum(r) / len(r):.3f}" if r else f"{g}_reward=nan"
        for g, r in outcomes.rewards.items()
    )
    rate = outcomes.captured / outcomes.evaders if outcomes.evaders else float("nan")
    print(
        f"benchmarl_{'mappo' if args.mappo else 'ippo'} {args.players}"
        f"{' discrete' if args.discrete else ''}: iterations={experiment.n_iters_performed} "
        f"frames={experiment.total_frames} games={outcomes.games} {means} "
        f"capture_rate={rate:.3f}"
    )


if __name__ == "__main__":
    main()
