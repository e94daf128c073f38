"""Tabular Q-learning on batched arenas: many games feeding each update of the same table.

``BatchedQLearning`` keeps ``qlearning``'s table, discretisation, action levels, greedy ties,
epsilon schedule (epsilon falls linearly over ``games`` finished games) and reinforcement
(Eq. 45 from the observed distances, or with ``reward="env"`` the env's reward, whose
reward fields ``rewards`` may change for training: ``agents.training.training_config``).
It plays ``arenas`` games at once on batched arenas
(``twocars.batch``) and, each step, updates every cell (s, a) that some of the m live cars
it drives visited with the mean of their temporal-difference errors::

    target_j = r_j + gamma max_a' Q(s'_j, a')     (r_j alone when game j ended)
    Q(s, a) += alpha * sum_{j: (s_j, a_j) = (s, a)} (target_j - Q(s, a)) / n(s, a)

With one transition per cell this is ``qlearning``'s update; with many, one step of alpha
towards their mean target (never a longer step than one transition's). Every step is one
array operation in a fixed order: the same seed gives the same table, bit for bit.

The other cars follow scripted policies (their array versions when they have them). A
trained agent acts as ``qlearning`` with the same table (``batch``, ``act``), and saves and
loads the same arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from agents.base import Agent
from agents.registry import register
from agents.tracks import Converged
from agents.training import (
    Checkpoints,
    TrainingReport,
    batched_plan,
    training_config,
)
from baselines.qlearning import QLearning
from twocars.config import GameConfig
from twocars.policies import Policy
from twocars.starts import Start


@register("qlearning_batched")
class BatchedQLearning(QLearning):
    """``qlearning`` trained on ``arenas`` games at once (see the module docstring)."""

    name = "qlearning_batched"
    training = "own"  # its batched loop (``train``); it keeps the online ``learn``
    benchmark_tracks = ("converged",)  # on the paper track it is ``qlearning``'s learner
    converged = Converged(
        env_steps=12_000_000,
        hyperparameters={
            "arenas": 256,
            "inputs": ["eps", "los_rate"],
            "spans": [[-1.0, 1.0], [-0.08, 0.08]],
            "bins": 15,
            "n_actions": 9,
            "reward": "env",
            "rewards": {"reward_far": 20.0},
            "gamma": 0.98,
            "alpha": 0.1,
            "alpha_end": 0.01,
            "epsilon_start": 0.1,
            "epsilon_end": 0.0,
            "games": 180_000,
        },
        measured="paper_1v1, 200 held-out starts, seeds 0/1/2: capture 0.955/0.94/0.93, "
        "time ratio 1.010-1.011, 52-71 s of training (2 cores, two at a time)",
    )
    """The converged track: 12M env-steps (about 208,000 games) on 256 arenas over
    (eps, los_rate), 15 x 15 cells spanning [-1, 1] rad and [-0.08, 0.08] rad/s (the range
    where proportional navigation's command is not saturated), 9 steering values; the env's
    reward with Eq. 45 cut off beyond 20 px (the discounted terminal +-1: the earliest
    capture), gamma 0.98; epsilon 0.1 -> 0 and alpha 0.1 -> 0.01 over 180,000 games (about
    10.4M env-steps), then greedy at alpha 0.01. Measured on seed 0 (the same starts, 2
    busy cores): with Eq. 45 (any inputs, spans up to 2M env-steps) 0.38-0.57; the
    terminal reward, narrow span and epsilon 0.1 -> 0 reach 0.76 at 2M and 0.87 at 5M but
    the greedy table keeps oscillating (0.73-0.79 at epsilon 0.05 -> 0) until alpha falls;
    alpha 0.3 0.68; 512 arenas 0.80 at 12M (each step's mean update averages more)."""

    def __init__(
        self,
        config: GameConfig,
        role: str = "pursuer",
        seed: int | None = None,
        arenas: int = 64,
        rewards: dict[str, Any] | None = None,
        **params: Any,
    ) -> None:
        super().__init__(config, role, seed, **params)
        self.rewards = dict(rewards or {})
        self._train_config = training_config(config, self.rewards)  # checks them
        if isinstance(arenas, bool) or not isinstance(arenas, int | np.integer) or arenas < 1:
            raise ValueError(f"arenas must be an integer >= 1, got {arenas!r}")
        self.arenas = int(arenas)

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        if config.realistic:
            return "batched arenas play the ideal game (no realism options)"
        return None

    def hyperparameters(self) -> dict[str, Any]:
        return {**super().hyperparameters(), "arenas": self.arenas, "rewards": self.rewards}

    def train(
        self,
        games: int,
        opponents: Mapping[str, Policy],
        starts: Sequence[Start] = (),
        seed: int = 0,
        progress: bool = False,
        *,
        env_steps: int | None = None,
        evaluate: Callable[[Agent], dict[str, Any]] | None = None,
        evaluate_every: int = 0,
    ) -> TrainingReport:
        """Play ``games`` games from ``starts`` (then from the sampler seeded with ``seed``),
        ``arenas`` at a time, driving every car of the agent's role, updating the table
        every step; with ``env_steps``, until that many env-steps are played. ``evaluate``
        every ``evaluate_every`` env-steps: the learning curve (``Agent.train``)."""
        from twocars.batch import BatchGame
        from twocars.outcomes import OUTCOMES
        from twocars.policies import steer_many

        cfg, p = self.config, self.params
        report = TrainingReport()
        mine, others, laws, games, next_starts = batched_plan(
            cfg, self.role, opponents, games, env_steps, starts, seed, self.arenas, report
        )
        if games == 0:
            return report

        q = np.asarray(self.q, dtype=np.float64)
        n_cells = q.size
        order = np.asarray(self._order)
        n = min(self.arenas, games)
        game = BatchGame(self._train_config, n)
        game.reset(next_starts(0, n))
        given = n
        playing = np.ones(n, dtype=bool)
        obs = game.observe()
        total = games if env_steps is None else env_steps
        bar = tqdm(total=total, desc=f"training {self.name}", disable=not progress, leave=False)

        def evaluate_table(agent: Agent) -> dict[str, Any]:
            self.q = q.tolist()  # the table as it is now, for ``batch`` and ``act``
            return {} if evaluate is None else evaluate(agent)

        curve = evaluate_table if evaluate is not None else None
        clock = Checkpoints(self, report, curve, evaluate_every)
        while report.games < games and (env_steps is None or report.env_steps < env_steps):
            live = game.alive[:, mine]
            rows = obs[:, mine][live]
            s = self.states(rows)
            greedy = order[q[s][:, order].argmax(axis=1)]
            explore = self._rng.random(len(rows)) < self.epsilon
            a = np.where(explore, self._rng.integers(0, p.n_actions, len(rows)), greedy)
            steering = np.zeros(game.x.shape)
            own = np.zeros(live.shape)
            own[live] = self.levels[a]
            steering[:, mine] = own
            if others:
                steering[:, others] = steer_many(laws, obs[:, others], game.alive[:, others])
            next_obs, rewards, terminated, _, outcome = game.step(steering)
            played = int(live.any(axis=1).sum())
            report.env_steps += played
            after = next_obs[:, mine][live]
            r = self._eq45.batch(rows, after) if p.reward == "eq45" else rewards[:, mine][live]
            ended = terminated[:, mine][live]
            target = np.where(ended, r, r + p.gamma * q[self.states(after)].max(axis=1))
            cell = s * p.n_actions + a
            flat = q.reshape(-1)
            count = np.bincount(cell, minlength=n_cells)
            error = np.bincount(cell, target - flat[cell], minlength=n_cells)
            hit = count > 0
            flat[hit] += self.alpha * error[hit] / count[hit]
            for code in outcome[:, mine][live & (outcome[:, mine] > 0)].tolist():
                report.outcomes[OUTCOMES[code]] = report.outcomes.get(OUTCOMES[code], 0) + 1
            done = np.flatnonzero(game.over() & playing)
            for _ in done.tolist():
                report.games += 1
                self.end_game()
            bar.update(len(done) if env_steps is None else played)
            fresh = done[: max(0, games - given)]
            playing[done[len(fresh) :]] = False
            if len(fresh):
                game.reset(next_starts(given, len(fresh)), mask=np.isin(np.arange(n), fresh))
                given += len(fresh)
            obs = next_obs
            if len(fresh):
                obs[fresh] = game.observe(fresh)
            clock.check()
        bar.close()
        self.q = q.tolist()
        report.wall_time_s = clock.elapsed()
        return report
