"""The N-player reference: the pursuers' best routes against evaders whose paths are known
(the paper's evaders seek the target, disregarding the pursuers).

A pursuer's route takes one evader, or two in turn: each leg is the time-optimal
interception of the 1v1 solver (``baselines.optimal.intercept``), the second flown from
where the first capture leaves the pursuer, against the second evader's path from then on.
Each evader is captured at the earliest time a route reaches it; a team plan is one route
(or none) per pursuer, and the best one, in this order, captures the most evaders, then
makes the last capture (the game's time) earliest, then takes the least total time. The
search runs over every combination of routes (125 for 3v2: five per pursuer); with more
combinations than ``MAX_COMBINATIONS`` it falls back on routes of one evader each, the best
one-to-one assignment (``baselines.assignment.best_assignment``).

Routes of two matter even with more pursuers than evaders: on the benchmark's 200 3v2
evaluation starts the plan ends the game sooner than the best one-to-one assignment on 55
(by up to 59%), and wins 36 that the assignment loses. The search is not exhaustive: a
route's first leg is its earliest capture, not the capture leaving the pursuer best placed
for the second evader, so proportional navigation beats the plan on 10 of those starts (by
up to 19%; measured, ``python -m benchmarks.run --agents optimal,pn,pure_pursuit
--scenarios pursuit_3v2``). The cars are sensors that pass through each other
(``twocars.arena``), so routes do not interfere; a route whose first evader was caught by
another pursuer still flies its second leg on time. ``winnable`` is the start filter
keeping the starts on which the best plan captures every evader.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from baselines.assignment import best_assignment
from baselines.optimal import Interception, inside_path, intercept, pose_after
from twocars.config import GameConfig
from twocars.starts import Pose, Start

MAX_COMBINATIONS = 50_000
"""Most route combinations searched; beyond, one evader per pursuer (an assignment)."""
Path = tuple[np.ndarray, np.ndarray, bool]


@dataclass(frozen=True)
class Route:
    """A pursuer's route: the ``evaders`` it captures in turn, by its ``legs`` (each leg
    starting the step the one before captures), at ``times`` (s from now)."""

    evaders: tuple[int, ...]
    legs: tuple[Interception, ...]
    times: tuple[float, ...]

    def steering(self, step: int) -> float:
        """The pursuer's steering at ``step`` (0 = now) of this route."""
        for leg in self.legs[:-1]:
            if step < leg.steps:
                return leg.steering(step)
            step -= leg.steps
        return self.legs[-1].steering(step)


@dataclass(frozen=True)
class TeamPlan:
    """The N-player reference from one state: every pursuer's earliest interception of
    every evader (``interceptions[i][j]``), each pursuer's route in the best plan
    (``routes[i]``, None: none), and the game's time under it, the last capture (inf when
    some evader is left uncaptured)."""

    interceptions: tuple[tuple[Interception, ...], ...]
    routes: tuple[Route | None, ...]
    time: float

    @property
    def won(self) -> bool:
        """Whether the pursuers capture every evader under the plan."""
        return math.isfinite(self.time)

    def times(self) -> np.ndarray:
        """Each pursuer's earliest capture of each evader alone (s, inf: none)."""
        rows = [[c.time for c in row] for row in self.interceptions]
        return np.array(rows, dtype=np.float64).reshape(len(rows), -1)


def _routes(
    config: GameConfig, pose: Pose, paths: list[Path], singles: tuple[Interception, ...]
) -> list[Route]:
    """A pursuer's routes: each evader it can capture alone, and each ordered pair."""
    routes = []
    for j, first in enumerate(singles):
        if not first.capturable:
            continue
        routes.append(Route((j,), (first,), (first.time,)))
        after = pose_after(config, pose, first, first.steps)
        for k, (xs, ys, reached) in enumerate(paths):
            if k == j or len(xs) <= first.steps:
                continue  # (an evader at the target by then is out of the game)
            second = intercept(config, after, (xs[first.steps :], ys[first.steps :], reached))
            if second.capturable:
                routes.append(
                    Route((j, k), (first, second), (first.time, first.time + second.time))
                )
    return routes


def _score(combination: tuple[Route | None, ...], n_e: int) -> tuple[int, float, float]:
    """The order of plans: most captures, then the earliest last capture, then the total."""
    when = [math.inf] * n_e
    for route in combination:
        for j, t in zip(route.evaders if route else (), route.times if route else (), strict=True):
            when[j] = min(when[j], t)
    done = [t for t in when if math.isfinite(t)]
    return -len(done), max(done, default=0.0), sum(done)


def team_plan(config: GameConfig, pursuers: list[Pose], evaders: list[Pose]) -> TeamPlan:
    """The ``TeamPlan`` of pursuers and target-seeking evaders at these poses (the module's
    docstring), each evader's path known (``inside_path``)."""
    if config.target is None:
        raise ValueError("the interception solver needs the paper's target-seeking evader")
    paths = [inside_path(config, e) for e in evaders]
    rows = tuple(tuple(intercept(config, p, path) for path in paths) for p in pursuers)
    n_e = len(evaders)
    options: list[list[Route | None]] = [
        [None, *_routes(config, p, paths, row)] for p, row in zip(pursuers, rows, strict=True)
    ]
    if math.prod(len(o) for o in options) > MAX_COMBINATIONS:  # one evader each
        pairs = dict(best_assignment(np.array([[c.time for c in row] for row in rows])))
        best = tuple(
            Route((pairs[i],), (rows[i][pairs[i]],), (rows[i][pairs[i]].time,))
            if i in pairs
            else None
            for i in range(len(pursuers))
        )
    else:
        best = min(itertools.product(*options), key=lambda c: _score(c, n_e))
    captured, last, _ = _score(best, n_e)
    return TeamPlan(rows, best, last if -captured == n_e else math.inf)


def _poses(config: GameConfig, start: Start) -> tuple[list[Pose], list[Pose]]:
    return (
        [start[f"pursuer_{i}"] for i in range(config.n_pursuers)],
        [start[f"evader_{j}"] for j in range(config.n_evaders)],
    )


def solve_team(config: GameConfig, start: Start) -> TeamPlan:
    """The ``TeamPlan`` from a start of the paper's game with any number of cars."""
    return team_plan(config, *_poses(config, start))


def winnable(config: GameConfig, start: Start) -> bool:
    """Condition 3 for N players (a ``twocars.starts.sample_start`` filter): every evader is
    interceptable by some pursuer, and the best plan (``solve_team``) captures every evader
    before it reaches the target, every car staying in the arena. For 1v1 it is
    ``capturable``. (Stricter than "every evader interceptable by some pursuer": two
    evaders only one pursuer can reach, one after the other too late, are not both
    captured.)"""
    if config.target is None:
        raise ValueError("the interception solver needs the paper's target-seeking evader")
    pursuers, evaders = _poses(config, start)
    for pose in evaders:  # first the cheap test: some pursuer reaches each evader alone
        path = inside_path(config, pose)
        if not any(intercept(config, p, path).capturable for p in pursuers):
            return False
    return team_plan(config, pursuers, evaders).won
