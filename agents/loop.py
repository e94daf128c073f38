"""The game loop, written once: every car's driver acts on its observation, the env steps.

``play_game`` plays one game of a parallel env from a start, every car driven by a policy
(a ``twocars.policies`` law or an agent, greedy unless the car is in ``explore``; an agent
declaring ``sees_state`` is also handed the game's global state, ``env.state()``), and
returns its ``GameRecord``: how each car's game ended and the game's length in steps (the
record ``benchmarks.evaluate`` gives on both its paths, single env and batched arenas).
``on_step`` sees every transition (the online training loop learns from them).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np

from agents.base import Agent
from twocars.outcomes import OUTCOMES
from twocars.policies import Policy
from twocars.starts import Start


class Ending(TypedDict):
    """How a car's game ended: the outcome's name, the time (s) and the point (the
    interception point for a capture), plain JSON-ready values."""

    outcome: str
    time: float
    point: tuple[float, float]


class GameRecord(TypedDict):
    """One game: every car's ``Ending`` (in the order they ended) and its length in steps."""

    outcomes: dict[str, Ending]
    steps: int


@dataclass(frozen=True)
class Step:
    """One step of a game: the observations acted on, each driver's steering, and what the
    env returned."""

    obs: dict[str, np.ndarray]
    actions: dict[str, float]
    next_obs: dict[str, np.ndarray]
    rewards: dict[str, float]
    terminated: dict[str, bool]
    truncated: dict[str, bool]
    infos: dict[str, dict[str, Any]]


def ending(info: Mapping[str, Any]) -> Ending:
    """A car's ``Ending`` from its final info."""
    return {
        "outcome": OUTCOMES[int(info["outcome"])],
        "time": float(info["time"]),
        "point": (float(info["point"][0]), float(info["point"][1])),
    }


def play_game(
    env: Any,
    drivers: Mapping[str, Policy],
    start: Start | str,
    *,
    seed: int | None = None,
    explore: Collection[str] = (),
    until: Collection[str] | None = None,
    on_reset: Callable[[dict[str, dict[str, Any]]], None] | None = None,
    on_step: Callable[[Step], None] | None = None,
) -> GameRecord:
    """Play one game of the parallel ``env`` from ``start`` (reset with ``seed``), every car
    driven by ``drivers[car]``: ``act(obs, explore=True)`` for the agents of the cars in
    ``explore``, the greedy steering (``driver(obs)``) for the others. Every agent among the
    drivers begins the game (``begin_game``) after the reset, which ``on_reset`` sees (its
    infos). The game runs until none of ``until`` (default: every car) is playing;
    ``on_step`` sees each step."""
    obs, infos = env.reset(seed=seed, options={"initial_state": start})
    agents = list({id(d): d for d in drivers.values() if isinstance(d, Agent)}.values())
    for agent in agents:
        agent.begin_game()
    planners = [a for a in agents if a.sees_state]
    for agent in planners:
        agent.see_state(env.state())
    if on_reset is not None:
        on_reset(infos)
    watched = list(env.possible_agents if until is None else until)
    record: GameRecord = {"outcomes": {}, "steps": 0}
    while any(a in env.agents for a in watched):
        chosen: dict[str, float] = {}
        for car in env.agents:
            driver = drivers[car]
            chosen[car] = driver.act(obs[car], explore=True) if car in explore else driver(obs[car])  # type: ignore[attr-defined]
        actions = {car: np.array([value], np.float32) for car, value in chosen.items()}
        next_obs, rewards, terms, truncs, infos = env.step(actions)
        record["steps"] += 1
        for agent in planners:
            agent.see_state(env.state())
        for car, info in infos.items():
            if terms[car] or truncs[car]:
                record["outcomes"][car] = ending(info)
        if on_step is not None:
            on_step(Step(obs, chosen, next_obs, rewards, terms, truncs, infos))
        obs = next_obs
    return record
