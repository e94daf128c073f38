"""The online training loop: one learning agent inside the game, the other cars scripted.

Every game starts from a seeded sampler (optionally filtered, e.g. condition 3's
``baselines.optimal.capturable``); the agent acts with exploration and learns from every
transition. One generator (``seed``) draws the starts; the agent's own draws the noise.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import twocars
from agents.base import Agent
from twocars.config import GameConfig
from twocars.starts import StartFilter, sample_start

Policy = Callable[[np.ndarray], float]


@dataclass
class TrainingReport:
    """What a training run cost and how its games ended."""

    games: int = 0
    env_steps: int = 0
    wall_time_s: float = 0.0
    """Time in the game loop (acting, stepping, learning, evaluating)."""
    starts_time_s: float = 0.0
    """Time drawing the starts (with condition 3's filter, the interception solver)."""
    outcomes: dict[str, int] = field(default_factory=dict)
    curve: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "games": self.games,
            "env_steps": self.env_steps,
            "wall_time_s": self.wall_time_s,
            "starts_time_s": self.starts_time_s,
            "outcomes": dict(self.outcomes),
            "curve": list(self.curve),
        }


def train_online(
    agent: Agent,
    config: GameConfig,
    games: int,
    seed: int,
    opponents: Mapping[str, Policy],
    learner: str | None = None,
    start_filter: StartFilter | None = None,
    evaluate_every: int = 0,
    evaluate: Callable[[Agent], dict[str, Any]] | None = None,
    progress: bool = False,
) -> TrainingReport:
    """Train ``agent`` (driving ``learner``, by default its role's first car) for ``games``."""
    learner = learner or f"{agent.role}_0"
    env = twocars.parallel_env(config=config)
    missing = [a for a in env.possible_agents if a != learner and a not in opponents]
    if missing:
        raise ValueError(f"no policy for the scripted agents {missing}")
    rng = np.random.default_rng(seed)
    report = TrainingReport()
    t0 = time.perf_counter()
    starts = [
        sample_start(config, rng, start_filter)
        for _ in tqdm(range(games), desc="drawing starts", disable=not progress, leave=False)
    ]
    report.starts_time_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    end_game = getattr(agent, "end_game", None)
    for game in tqdm(
        range(games), desc=f"training {agent.name}", disable=not progress, leave=False
    ):
        obs, _ = env.reset(options={"initial_state": starts[game]})
        agent.begin_game()
        while learner in env.agents:
            a = agent.act(obs[learner], explore=True)
            actions = {learner: np.array([a], np.float32)}
            for name in env.agents:
                if name != learner:
                    actions[name] = np.array([opponents[name](obs[name])], np.float32)
            next_obs, rewards, terms, truncs, infos = env.step(actions)
            agent.learn(
                obs[learner],
                a,
                rewards[learner],
                next_obs[learner],
                terms[learner],
                truncs[learner],
            )
            obs = next_obs
            report.env_steps += 1
        outcome = infos[learner]["outcome"]
        report.outcomes[outcome] = report.outcomes.get(outcome, 0) + 1
        report.games += 1
        if end_game is not None:
            end_game()
        if evaluate is not None and evaluate_every and (game + 1) % evaluate_every == 0:
            report.curve.append({"games": game + 1, **evaluate(agent)})
    report.wall_time_s = time.perf_counter() - t0
    return report
