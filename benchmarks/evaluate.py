"""Playing policies over a fixed, seeded set of starts, and the figures of a benchmark run.

Both ways of playing give the same records, ``agents.loop.GameRecord`` (every car's
``Ending`` and the game's length in steps): the single env's through the one game loop
(``agents.loop.play_game``), the batched arenas' from their arrays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import twocars
from agents.base import Agent
from agents.loop import Ending, GameRecord, Step, ending, play_game
from agents.training import draw_starts
from twocars.config import GameConfig
from twocars.outcomes import OUTCOMES
from twocars.policies import Policy
from twocars.starts import Start, StartFilter

__all__ = [
    "Ending",
    "GameRecord",
    "batchable",
    "ending",
    "evaluation_starts",
    "game_time",
    "play",
    "play_games",
    "play_games_batched",
    "summarise",
    "time_ratios",
    "trajectory",
]


def evaluation_starts(
    config: GameConfig, n: int, seed: int, accept: StartFilter | None = None
) -> list[Start]:
    """``n`` starts from one seeded generator (the same seed gives the same set)."""
    return draw_starts(config, n, seed, accept)


def play_games(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start], seed: int = 0
) -> list[GameRecord]:
    """Play one game from each start; returns per game the outcome of every car and the
    game's length in steps. Game k is reset with ``seed + k`` (the experiment preset's
    noise, jitter and packet loss are then reproducible)."""
    env = twocars.parallel_env(config=config)
    return [play_game(env, policies, start, seed=seed + k) for k, start in enumerate(starts)]


def batchable(policy: Policy) -> bool:
    """Whether ``policy`` plays on batched arenas: an agent declaring itself ``batched``, or
    a plain law with an array version ``batch`` (``twocars.policies``)."""
    if isinstance(policy, Agent):
        return policy.batched
    return callable(getattr(policy, "batch", None))


def play(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start], seed: int = 0
) -> list[GameRecord]:
    """``play_games_batched`` when it plays the same games (the ideal game, and every policy
    ``batchable``), else ``play_games``."""
    every = all(batchable(policies[a]) for a in config.agents)
    if every and not config.realistic and len(starts) > 1:
        return play_games_batched(config, policies, starts)
    return play_games(config, policies, starts, seed)


def summarise(games: Sequence[GameRecord], evaders: Sequence[str]) -> dict[str, float]:
    """Capture rate, escape rate (target reached) and mean capture time, over evaders."""
    captured, escaped, times = 0, 0, []
    for game in games:
        for e in evaders:
            info = game["outcomes"][e]
            if info["outcome"] == "captured":
                captured += 1
                times.append(info["time"])
            elif info["outcome"] in ("reached_target", "opponents_out"):
                escaped += 1
    total = len(games) * len(evaders)
    return {
        "capture_rate": captured / total if total else float("nan"),
        "escape_rate": escaped / total if total else float("nan"),
        "mean_capture_time": float(np.mean(times)) if times else float("nan"),
    }


def trajectory(
    config: GameConfig, policies: Mapping[str, Policy], start: Start | str, seed: int = 0
) -> dict[str, Any]:
    """Every car's positions through one game from ``start`` (the env reset with ``seed``:
    the realism options' draws reproducible), and how it ended."""
    env = twocars.parallel_env(config=config)
    paths: dict[str, list[Any]] = {}

    def first(infos: dict[str, dict[str, Any]]) -> None:
        paths.update({a: [infos[a]["pose"][:2]] for a in env.possible_agents})

    def follow(step: Step) -> None:
        for a, info in step.infos.items():
            paths[a].append(info["pose"][:2])

    game = play_game(env, policies, start, seed=seed, on_reset=first, on_step=follow)
    return {"paths": {a: np.array(p) for a, p in paths.items()}, "final": game["outcomes"]}


def game_time(game: GameRecord) -> float:
    """When the pursuers won ``game`` (played to its end: every car's ending recorded): the
    time of its last capture (s); inf when some evader was not captured."""
    endings = [e for car, e in game["outcomes"].items() if car.startswith("evader")]
    if not endings or any(e["outcome"] != "captured" for e in endings):
        return float("inf")
    return max(e["time"] for e in endings)


def time_ratios(games: Sequence[GameRecord], optimal_times: Sequence[float]) -> list[float]:
    """The game's time (``game_time``: its last capture) over the optimal time, for every
    game in which every evader was captured and the optimal time is finite."""
    out = []
    for game, best in zip(games, optimal_times, strict=True):
        time = game_time(game)
        if np.isfinite(time) and np.isfinite(best) and best > 0:
            out.append(time / best)
    return out


def play_games_batched(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start]
) -> list[GameRecord]:
    """``play_games`` on batched arenas (``twocars.batch``): every start at once, the same
    records as the single env."""
    from twocars.batch import BatchGame
    from twocars.policies import steer_many

    game = BatchGame(config, len(starts))
    game.reset(list(starts))
    obs = game.observe()
    names = config.agents
    laws = [policies[a] for a in names]
    games: list[GameRecord] = [{"outcomes": {}, "steps": 0} for _ in starts]
    while game.alive.any():
        steering = steer_many(laws, obs, game.alive)
        obs, _, terminated, truncated, outcome = game.step(steering)
        for a, i in np.argwhere(terminated | truncated):
            games[a]["outcomes"][names[i]] = Ending(
                outcome=OUTCOMES[int(outcome[a, i])],
                time=float(game.steps[a]) * config.dt,
                point=(float(game.x[a, i]), float(game.y[a, i])),
            )
            games[a]["steps"] = int(game.steps[a])
    return games
