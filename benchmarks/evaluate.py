"""Playing policies over a fixed, seeded set of starts, and the figures of a benchmark run."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

import twocars
from agents.training import draw_starts
from twocars.config import GameConfig
from twocars.outcomes import OUTCOMES
from twocars.starts import Start, StartFilter

Policy = Callable[[np.ndarray], float]


def evaluation_starts(
    config: GameConfig, n: int, seed: int, accept: StartFilter | None = None
) -> list[Start]:
    """``n`` starts from one seeded generator (the same seed gives the same set)."""
    return draw_starts(config, n, seed, accept)


def play_games(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start], seed: int = 0
) -> list[dict[str, Any]]:
    """Play one game from each start; returns per game the outcome of every car and the
    game's length in steps. Game k is reset with ``seed + k`` (the experiment preset's
    noise, jitter and packet loss are then reproducible)."""
    env = twocars.parallel_env(config=config)
    games = []
    for k, start in enumerate(starts):
        obs, _ = env.reset(seed=seed + k, options={"initial_state": start})
        outcomes: dict[str, dict[str, Any]] = {}
        while env.agents:
            actions = {a: np.array([policies[a](obs[a])], np.float32) for a in env.agents}
            obs, _, terms, truncs, infos = env.step(actions)
            for a, info in infos.items():
                if terms[a] or truncs[a]:
                    outcomes[a] = ending(info)
        games.append({"outcomes": outcomes, "steps": env._arena.steps})
    return games


def ending(info: Mapping[str, Any]) -> dict[str, Any]:
    """How a car's game ended, from its final info: the outcome's name, the time (s) and the
    point (the interception point for a capture), as plain JSON-ready values."""
    return {
        "outcome": OUTCOMES[int(info["outcome"])],
        "time": float(info["time"]),
        "point": (float(info["point"][0]), float(info["point"][1])),
    }


def play(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start], seed: int = 0
) -> list[dict[str, Any]]:
    """``play_games_batched`` when it plays the same games (the ideal game, and every policy
    has an array version ``batch``), else ``play_games``."""
    batchable = all(hasattr(policies[a], "batch") for a in config.agents)
    if batchable and not config.realistic and len(starts) > 1:
        return play_games_batched(config, policies, starts)
    return play_games(config, policies, starts, seed)


def summarise(games: Sequence[dict[str, Any]], evaders: Sequence[str]) -> dict[str, float]:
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


def trajectory(config: GameConfig, policies: Mapping[str, Policy], start: Start) -> dict[str, Any]:
    """Every car's positions through one game from ``start``, and how it ended."""
    env = twocars.parallel_env(config=config)
    obs, infos = env.reset(options={"initial_state": start})
    paths = {a: [infos[a]["pose"][:2]] for a in env.possible_agents}
    final: dict[str, Any] = {}
    while env.agents:
        actions = {a: np.array([policies[a](obs[a])], np.float32) for a in env.agents}
        obs, _, terms, truncs, infos = env.step(actions)
        for a, info in infos.items():
            paths[a].append(info["pose"][:2])
            if terms[a] or truncs[a]:
                final[a] = ending(info)
    return {"paths": {a: np.array(p) for a, p in paths.items()}, "final": final}


def time_ratios(games: Sequence[dict[str, Any]], optimal_times: Sequence[float]) -> list[float]:
    """Capture time / optimal capture time of every captured 1v1 game."""
    out = []
    for game, best in zip(games, optimal_times, strict=True):
        info = game["outcomes"]["evader_0"]
        if info["outcome"] == "captured" and np.isfinite(best) and best > 0:
            out.append(info["time"] / best)
    return out


def play_games_batched(
    config: GameConfig, policies: Mapping[str, Policy], starts: Sequence[Start]
) -> list[dict[str, Any]]:
    """``play_games`` on batched arenas (``twocars.batch``): every start at once, the same
    outcomes as the single env."""
    from twocars.batch import BatchGame
    from twocars.policies import steer_many

    game = BatchGame(config, len(starts))
    game.reset(list(starts))
    obs = game.observe()
    names = config.agents
    laws = [policies[a] for a in names]
    games: list[dict[str, Any]] = [{"outcomes": {}, "steps": 0} for _ in starts]
    while game.alive.any():
        steering = steer_many(laws, obs, game.alive)
        obs, _, terminated, truncated, outcome = game.step(steering)
        for a, i in np.argwhere(terminated | truncated):
            games[a]["outcomes"][names[i]] = {
                "outcome": OUTCOMES[int(outcome[a, i])],
                "time": float(game.steps[a]) * config.dt,
                "point": (float(game.x[a, i]), float(game.y[a, i])),
            }
            games[a]["steps"] = int(game.steps[a])
    return games
