"""The online training loop (agents with ``training = "online"``): one learning agent inside
the game loop (``agents.loop.play_game``), learning from every transition, the other cars
scripted (or learning at the same time).

The agent drives every car of ``learners`` (shared parameters: each car's transitions update
the same agent); the others follow ``opponents``. Each game starts from ``starts`` or, when
none are given, from the seeded sampler (optionally filtered, e.g. by condition 3's
``baselines.optimal.capturable``). The agent's own generator draws its exploration noise.
"""

from __future__ import annotations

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
from twocars.starts import Start, StartFilter, sample_start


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
            env, policies, starts[game], explore=drivers, until=learners, on_step=learn
        )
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
