"""The online training loop (agents with ``training = "online"``): one learning agent inside
the game loop (``agents.loop.play_game``), learning from every transition, the other cars
scripted (or learning at the same time).

The agent drives every car of ``learners`` (shared parameters: each car's transitions update
the same agent); the others follow ``opponents``. Each game starts from ``starts`` or, when
none are given, from the seeded sampler (optionally filtered, e.g. by condition 3's
``baselines.optimal.capturable``). The agent's own generator draws its exploration noise.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import twocars
from agents.base import Agent
from agents.loop import Step, play_game
from twocars.config import GameConfig
from twocars.outcomes import OUTCOMES
from twocars.policies import Policy
from twocars.starts import Start, StartFilter, StartPool, sample_start


@dataclass
class TrainingReport:
    """What a training run cost and how its games ended."""

    games: int = 0
    env_steps: int = 0
    wall_time_s: float = 0.0
    """Time in the game loop (acting, stepping, learning; not evaluating)."""
    starts_time_s: float = 0.0
    """Time drawing the starts (with condition 3's filter, the interception solver)."""
    outcomes: dict[str, int] = field(default_factory=dict)
    curve: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


TRAINING_REWARDS = ("capture_reward", "loss_reward", "reward_far", "step_reward_weight")
"""The game's reward fields a learner may change for its own training games
(``training_config``): the rewards it learns from, never the game it is evaluated in."""


def training_config(config: GameConfig, rewards: Mapping[str, Any] | None) -> GameConfig:
    """``config`` with the reward fields of ``rewards`` changed (``TRAINING_REWARDS`` only:
    the game itself, its cars, arena and rules, stays the one evaluated). E.g.
    ``{"step_reward_weight": 0.0}`` leaves the terminal terms alone (``{"reward_far": 20.0}``
    nearly so: Eq. 45 zero beyond 20 px): discounted, they reward the earliest capture."""
    if not rewards:
        return config
    if not isinstance(rewards, Mapping):
        raise ValueError(f"the training rewards must be a dict, got {rewards!r}")
    unknown = sorted(set(rewards) - set(TRAINING_REWARDS))
    if unknown:
        raise ValueError(
            f"training rewards may change only {list(TRAINING_REWARDS)}, got {unknown}"
        )
    return config.replace(**rewards)


class Checkpoints:
    """The learning curve of an agent's own loop (``Agent.train``'s ``evaluate`` every
    ``evaluate_every`` env-steps) and its training clock, evaluations excluded.

        clock = Checkpoints(agent, report, evaluate, evaluate_every)
        ...  # each step of the loop:
        report.env_steps += played
        clock.check()  # a curve point when a multiple of evaluate_every is passed
        ...
        report.wall_time_s = clock.elapsed()
    """

    def __init__(
        self,
        agent: Agent,
        report: TrainingReport,
        evaluate: Callable[[Agent], dict[str, Any]] | None,
        every: int,
    ) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 0:
            raise ValueError(f"evaluate_every must be an integer >= 0, got {every!r}")
        self.agent, self.report, self.evaluate = agent, report, evaluate
        self.every = every if evaluate is not None else 0
        self.next = self.every
        self._t0 = time.perf_counter()
        self._paused = 0.0

    def elapsed(self) -> float:
        """Training time so far, s (evaluations excluded)."""
        return time.perf_counter() - self._t0 - self._paused

    def check(self, env_steps: int | None = None) -> None:
        """Add a curve point if ``env_steps`` (default: the report's) passed the next
        multiple of ``every``."""
        steps = self.report.env_steps if env_steps is None else env_steps
        if not self.every or steps < self.next or self.evaluate is None:
            return
        self.next = (steps // self.every + 1) * self.every
        point = {"games": self.report.games, "env_steps": steps, "wall_time_s": self.elapsed()}
        t0 = time.perf_counter()
        figures = self.evaluate(self.agent)
        self._paused += time.perf_counter() - t0
        self.report.curve.append({**point, **figures})


def check_budget(games: int, env_steps: int | None) -> None:
    """``ValueError`` for a training budget that is not one (``Agent.train``'s)."""
    if env_steps is None:
        if isinstance(games, bool) or not isinstance(games, int) or games < 0:
            raise ValueError(f"games must be an integer >= 0, got {games!r}")
    elif isinstance(env_steps, bool) or not isinstance(env_steps, int) or env_steps < 1:
        raise ValueError(f"env_steps must be an integer >= 1 (or None), got {env_steps!r}")


def draw_starts(
    config: GameConfig,
    n: int,
    seed: int,
    start_filter: StartFilter | None = None,
    progress: bool = False,
) -> list[Start]:
    """``n`` starts from one seeded generator (the same seed gives the same list)."""
    rng = np.random.default_rng(seed)
    return [
        sample_start(config, rng, start_filter)
        for _ in tqdm(range(n), desc="drawing starts", disable=not progress, leave=False)
    ]


def batched_plan(
    config: GameConfig,
    role: str,
    opponents: Mapping[str, Policy],
    games: int,
    env_steps: int | None,
    starts: Sequence[Start],
    seed: int,
    arenas: int,
    report: TrainingReport,
) -> tuple[list[int], list[int], list[Policy], int, Callable[[int, int], list[Start]]]:
    """What a learner's own loop on batched arenas plays: its cars and the others, the
    others' policies, the number of games (unbounded with ``env_steps``) and the starts
    of games ``first .. first + count - 1`` (``starts`` in order, then drawn with ``seed``:
    all at once for ``games``, from a pool as needed for ``env_steps``; the drawing time
    goes into ``report``)."""
    names = config.agents
    mine = [k for k, a in enumerate(names) if a.startswith(role)]
    others = [k for k, a in enumerate(names) if k not in mine]
    missing = [names[k] for k in others if names[k] not in opponents]
    if missing:
        raise ValueError(f"no policy for the scripted agents {missing}")
    laws = [opponents[names[k]] for k in others]
    check_budget(games, env_steps)
    pool: StartPool | None = None
    if env_steps is not None:  # games without end: starts drawn as they are needed
        games = sys.maxsize
        pool = StartPool(config, np.random.default_rng(seed), 4 * arenas)
        given = list(starts)
    else:
        given = list(starts[:games])
        if len(given) < games:
            t0 = time.perf_counter()
            given += draw_starts(config, games - len(given), seed)
            report.starts_time_s = time.perf_counter() - t0

    def next_starts(first: int, count: int) -> list[Start]:
        out = given[first : first + count]
        if pool is not None and len(out) < count:
            out = out + pool.take_starts(count - len(out))
        return out

    return mine, others, laws, games, next_starts


TRAINING_STREAM = 0x7A1
"""The entropy that sets training games' env seeds apart from other uses of a run's seed."""


def game_seed(seed: int, game: int) -> int:
    """The env's seed for training game ``game`` of a run seeded ``seed``: the realism
    options' noise, jittered steps and lost packets drawn reproducibly, from a stream of
    their own (evaluation games are reset with ``seed + k``)."""
    return int(np.random.SeedSequence([TRAINING_STREAM, seed, game]).generate_state(1)[0])


def train_online(
    agent: Agent,
    config: GameConfig,
    games: int,
    seed: int,
    opponents: Mapping[str, Policy],
    learners: Sequence[str] | None = None,
    start_filter: StartFilter | None = None,
    starts: Sequence[Start] | None = None,
    evaluate_every: int = 0,
    evaluate: Callable[[Agent], dict[str, Any]] | None = None,
    progress: bool = False,
    co_learners: Mapping[str, Agent] | None = None,
) -> TrainingReport:
    """Train ``agent`` for ``games`` games, driving ``learners`` (default: every car of its
    role); ``co_learners`` (car -> agent) learn at the same time (simultaneous learning,
    e.g. a learning evader, Eqs 10-11); ``opponents`` drive the rest.
    ``evaluate(agent)`` every ``evaluate_every`` games fills the learning curve."""
    env = twocars.parallel_env(config=config)
    learners = list(learners or [a for a in env.possible_agents if a.startswith(agent.role)])
    drivers: dict[str, Agent] = {**dict.fromkeys(learners, agent), **(co_learners or {})}
    missing = [a for a in env.possible_agents if a not in drivers and a not in opponents]
    if missing:
        raise ValueError(f"no policy for the scripted agents {missing}")
    report = TrainingReport()
    if starts is None:
        t0 = time.perf_counter()
        starts = draw_starts(config, games, seed, start_filter, progress)
        report.starts_time_s = time.perf_counter() - t0
    if len(starts) < games:
        raise ValueError(f"{games} games need {games} starts, got {len(starts)}")
    distinct = list({id(a): a for a in drivers.values()}.values())
    policies: dict[str, Policy] = {**opponents, **drivers}

    def learn(step: Step) -> None:
        for name, a in step.actions.items():
            if name not in drivers:
                continue
            terminated, truncated = step.terminated[name], step.truncated[name]
            drivers[name].learn(
                step.obs[name], a, step.rewards[name], step.next_obs[name], terminated, truncated
            )
            if name in learners and (terminated or truncated):
                outcome = OUTCOMES[step.infos[name]["outcome"]]
                report.outcomes[outcome] = report.outcomes.get(outcome, 0) + 1

    elapsed = 0.0
    for game in tqdm(
        range(games), desc=f"training {agent.name}", disable=not progress, leave=False
    ):
        t0 = time.perf_counter()
        played = play_game(
            env, policies, starts[game], seed=game_seed(seed, game), explore=drivers,
            until=learners, on_step=learn,
        )  # fmt: skip
        report.env_steps += played["steps"]
        report.games += 1
        for a in distinct:
            a.end_game()
        elapsed += time.perf_counter() - t0
        if evaluate is not None and evaluate_every and (game + 1) % evaluate_every == 0:
            point = {"games": game + 1, "env_steps": report.env_steps, "wall_time_s": elapsed}
            report.curve.append({**point, **evaluate(agent)})
    report.wall_time_s = elapsed
    return report
