"""The N-player reference: every pursuer's time-optimal interception of every evader (the
1v1 solver, ``baselines.optimal.intercept``, per pair: the evaders seek the target along
known paths, disregarding the pursuers), and the best one-to-one assignment of pursuers to
evaders by those times (``baselines.assignment.best_assignment``). The game's reference
time is its last capture under that assignment; ``winnable`` is the start filter keeping
the starts on which it captures every evader.

One pursuer takes one evader (see ``baselines.assignment``): the built-in N-player games
have at least as many pursuers as evaders (2v1, 3v2), so the last capture, which is the
game's time, loses nothing by it; a spare pursuer may still capture an evader earlier, never
the last one later. The cars are sensors that pass through each other (``twocars.arena``),
so the interceptions do not interfere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baselines.assignment import best_assignment, last_capture
from baselines.optimal import Interception, inside_path, intercept
from twocars.config import GameConfig
from twocars.starts import Pose, Start


@dataclass(frozen=True)
class TeamPlan:
    """The N-player reference from one state: every pursuer's earliest interception of
    every evader (``interceptions[i][j]``), the best assignment of pursuers to evaders by
    those times (``pairs``, ``baselines.assignment.best_assignment``) and the game's time
    under it, the last capture (inf when some evader is left uncaptured)."""

    interceptions: tuple[tuple[Interception, ...], ...]
    pairs: tuple[tuple[int, int], ...]
    time: float

    @property
    def won(self) -> bool:
        """Whether the pursuers capture every evader under the assignment."""
        return math.isfinite(self.time)

    def times(self) -> np.ndarray:
        """The capture times (s, inf: none), pursuers x evaders."""
        return np.array([[c.time for c in row] for row in self.interceptions]).reshape(
            len(self.interceptions), -1
        )


def team_plan(
    config: GameConfig,
    pursuers: list[Pose],
    evaders: list[Pose],
) -> TeamPlan:
    """The ``TeamPlan`` of pursuers and target-seeking evaders at these poses: the 1v1
    solver (``intercept``) for every pair, each evader's path known (``inside_path``)."""
    if config.target is None:
        raise ValueError("the interception solver needs the paper's target-seeking evader")
    paths = [inside_path(config, e) for e in evaders]
    rows = tuple(tuple(intercept(config, p, path) for path in paths) for p in pursuers)
    plan = TeamPlan(rows, (), math.inf)
    times = plan.times()
    pairs = best_assignment(times)
    return TeamPlan(rows, tuple(pairs), last_capture(times, pairs))


def _poses(config: GameConfig, start: Start) -> tuple[list[Pose], list[Pose]]:
    return (
        [start[f"pursuer_{i}"] for i in range(config.n_pursuers)],
        [start[f"evader_{j}"] for j in range(config.n_evaders)],
    )


def solve_team(config: GameConfig, start: Start) -> TeamPlan:
    """The ``TeamPlan`` from a start of the paper's game with any number of cars."""
    return team_plan(config, *_poses(config, start))


def winnable(config: GameConfig, start: Start) -> bool:
    """Condition 3 for N players (a ``twocars.starts.sample_start`` filter): under the best
    assignment (``solve_team``) every evader is captured by a pursuer of its own before it
    reaches the target, every car staying in the arena. For 1v1 it is ``capturable``.
    (Stricter than "every evader interceptable by some pursuer": two evaders only one
    pursuer can reach are not both captured.)"""
    if config.target is None:
        raise ValueError("the interception solver needs the paper's target-seeking evader")
    pursuers, evaders = _poses(config, start)
    times = np.full((len(pursuers), len(evaders)), math.inf)
    for j, pose in enumerate(evaders):
        path = inside_path(config, pose)
        for i, p in enumerate(pursuers):
            times[i, j] = intercept(config, p, path).time
        if not np.isfinite(times[:, j]).any():
            return False  # no pursuer reaches this evader: no need to solve the others
    return math.isfinite(last_capture(times, best_assignment(times)))
