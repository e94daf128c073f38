"""A planning best response: the evader's steering searched, start by start, against a frozen,
deterministic pursuer (the ``"search"`` candidate of ``benchmarks.exploit``).

In a deterministic game with a known, frozen pursuer an open-loop plan is a legitimate evader
strategy: the evader observes its start (its first observation identifies it) and plays the
plan step by step. A plan here is piecewise-constant steering in [-1, 1]: ``segments`` values
over the first ``horizon`` steps (default the whole game, ``config.max_cycles``), then the
scenario's scripted evader (the paper's target-seeking one; the classic game's ``evade``) if
the game lasts longer. The cross-entropy method searches it, per start: a population of plans
per iteration (the first uniform, with the constant turns among them), the best fifth kept
(with the elites of the iteration before), the next drawn around them; seeded
(``np.random.default_rng(seed)``). The scripted evader's own game is a candidate too: the
best response is never worse than it by the search's measure. Every plan of every start is
played at once on batched arenas (``twocars.batch.BatchGame``, a pool of arenas restarted as
their games end), the pursuer acting through ``twocars.policies.steer_many`` as in the
batched vector envs (its array version ``batch``).

What is maximised, lexicographically (``score``): the evader wins (reaches the target, or the
pursuer leaves the arena), sooner is better; then it is not captured and stays inside until
the time out (closer to the target is better); then it is captured, later is better; last,
it leaves the arena (later is better). In the classic game (no target) this is its survival
time. A start is settled once the evader wins (in the classic game: survives).

Honestly said: the planner is told the start (it searches on the very starts it is evaluated
on, validation and held-out alike) and it knows the pursuer (it plays it in its rollouts).
That is what a best response is; the result is still a lower bound on the pursuer's
exploitability (a better plan may exist). ``SearchEvader`` plays the plans in the single env
(``benchmarks.evaluate.play``): the batched arenas reproduce the single env's games (within
float rounding, ``tests/test_batch.py``), so the plan found is the plan played; the steering
is rounded to float32 in the rollouts, as the single env's action space does. The pursuer
must have an array version (``benchmarks.evaluate.batchable``): a stateful, per-game planner
(``optimal``) cannot be played on shared arenas and is not searched against.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.base import Agent
from benchmarks.evaluate import batchable
from twocars.batch import BatchGame
from twocars.config import GameConfig
from twocars.observation import index, wrap
from twocars.outcomes import CAPTURED, LEFT, OPPONENTS_OUT, REACHED, TIME_OUT
from twocars.policies import Policy, steer_many
from twocars.starts import Start, start_poses

KEY = index("x", "y", "heading", "x_rel", "y_rel", "psi")
"""The entries of the first observation that identify a start (own pose, the pursuer's)."""
_ANGLES = np.array([False, False, True, False, False, True])
_TD = int(index("target_distance")[0])
RESULTS = ("left_arena", "captured", "time_out", "win")
"""The evader's results by ``score`` class (``int(score)``)."""
_CLASS = {"left_arena": 0, "captured": 1, "time_out": 2, "reached_target": 3, "opponents_out": 3}
MATCH_TOLERANCE = 1e-3
"""How far (px, rad) a first observation may be from a planned start's and still be it (the
single env's and the batched arenas' observations agree within float32 rounding)."""


@dataclass(frozen=True)
class SearchBudget:
    """The search's budget: ``population`` plans per start and iteration, ``iterations``
    iterations (at most ``population x iterations`` games per start, and one of the scripted
    evader), plans of ``segments`` constant steerings over ``horizon`` steps (None: the
    game's ``max_cycles``), the best ``elite`` fraction kept, ``arenas`` batched arenas."""

    population: int = 64
    iterations: int = 8
    segments: int = 10
    horizon: int | None = None
    elite: float = 0.2
    arenas: int = 2048

    def __post_init__(self) -> None:
        for key in ("population", "iterations", "segments", "arenas"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"SearchBudget.{key} must be an integer >= 1, got {value!r}")
        if self.horizon is not None and (not isinstance(self.horizon, int) or self.horizon < 1):
            raise ValueError(f"SearchBudget.horizon must be None or >= 1, got {self.horizon!r}")
        if not 0.0 < self.elite <= 1.0:
            raise ValueError(f"SearchBudget.elite must be in (0, 1], got {self.elite!r}")

    @classmethod
    def for_games(cls, games: int) -> SearchBudget:
        """The budget ``benchmarks.exploit.best_response_metrics`` gives for a run budget of
        ``games`` (the learners' games): the full one from 1000 games, smaller below."""
        if games >= 1000:
            return cls()
        return cls(population=max(4, min(64, games // 16)), iterations=max(1, min(8, games // 125)))


def score(
    config: GameConfig, outcome: np.ndarray, steps: np.ndarray, target: np.ndarray
) -> np.ndarray:
    """The evader's result of games (outcome codes, lengths in steps, final distances to the
    target), higher is better: a win in [3, 4), a time out in [2, 3), a capture in [1, 2),
    leaving the arena in [0, 1)."""
    t = np.asarray(steps, dtype=np.float64) / config.max_cycles
    win = np.isin(outcome, (REACHED, OPPONENTS_OUT))
    near = 0.0 if config.target is None else 1.0 - np.asarray(target) / config.diagonal
    return np.select(
        [win, outcome == TIME_OUT, outcome == CAPTURED, outcome == LEFT],
        [3.0 + 0.99 * (1.0 - t), 2.0 + 0.99 * np.clip(near, 0.0, 1.0), 1.0 + 0.99 * t, 0.99 * t],
        default=0.0,
    )


def settled(config: GameConfig) -> float:
    """The score from which a start needs no more search: a win with a target, a time out
    (survival) without."""
    return 3.0 if config.target is not None else 2.0


def rollouts(
    config: GameConfig,
    pursuer: Policy,
    scripted: Policy,
    poses: np.ndarray,
    plans: np.ndarray,
    horizon: int,
    arenas: int = 2048,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Play game j from ``poses[j]`` (cars, 3) with the evader steering ``plans[j]`` (its
    segments over ``horizon`` steps; the ``scripted`` evader after them, or throughout for a
    row of NaN), the ``pursuer`` acting on its observations. Up to ``arenas`` games at once,
    an arena restarted with the next game as its game ends. Returns every game's evader
    outcome code, length (steps) and final distance to the target."""
    n_jobs, segments = plans.shape
    p, e = config.agents.index("pursuer_0"), config.agents.index("evader_0")
    seg_len = -(-horizon // segments)
    whole = np.isnan(plans).any(axis=1)  # the scripted evader's own game
    table = np.nan_to_num(plans).astype(np.float32).astype(np.float64)  # the env's float32
    outcome = np.zeros(n_jobs, dtype=np.int64)
    length = np.zeros(n_jobs, dtype=np.int64)
    target = np.zeros(n_jobs)
    if n_jobs == 0:
        return outcome, length, target
    n = min(arenas, n_jobs)
    game = BatchGame(config, n)
    job = np.arange(n)
    game.reset_poses(poses[:n], job)
    following, obs = n, game.observe()
    busy = np.ones(n, dtype=bool)
    steering = np.zeros((n, game.n_cars))
    while busy.any():
        steering[:, p] = steer_many([pursuer], obs[:, [p]], game.alive[:, [p]])[:, 0]
        k = game.steps
        planned = busy & ~whole[job] & (k < horizon)
        steering[:, e] = np.where(planned, table[job, np.minimum(k // seg_len, segments - 1)], 0.0)
        tail = np.flatnonzero(busy & ~planned & game.alive[:, e])
        if len(tail):
            steering[tail, e] = steer_many([scripted], obs[tail][:, [e]])[:, 0]
        steering = steering.astype(np.float32).astype(np.float64)  # as the single env's
        obs, _, terminated, truncated, codes = game.step(steering)
        done = np.flatnonzero(busy & (terminated[:, e] | truncated[:, e]))
        if not len(done):
            continue
        outcome[job[done]] = codes[done, e]
        length[job[done]] = game.steps[done]
        target[job[done]] = obs[done, e, _TD]
        more = done[: max(0, n_jobs - following)]
        busy[done[len(more) :]] = False
        if len(more):
            job[more] = np.arange(following, following + len(more))
            following += len(more)
            game.reset_poses(poses[job[more]], more)
            obs[more] = game.observe(more)
    return outcome, length, target


def unsearchable(pursuer: Policy) -> str | None:
    """Why the search cannot play against ``pursuer`` (None: it can)."""
    if not batchable(pursuer):
        return "the search plays the pursuer on batched arenas: it has no array version"
    return None


def ready(evader: Policy, starts: Sequence[Start]) -> Policy:
    """``evader``, ready to play from ``starts``: a ``SearchEvader`` searches those it has no
    plan for; any other evader is returned as it is."""
    if isinstance(evader, SearchEvader):
        evader.plan(starts)
    return evader


def first_keys(config: GameConfig, starts: Sequence[Start]) -> np.ndarray:
    """The evader's first observation entries that identify each start (``KEY``)."""
    game = BatchGame(config, len(starts))
    game.reset(list(starts))
    return game.observe()[:, config.agents.index("evader_0")][:, KEY].astype(np.float64)


def cem_plans(
    config: GameConfig,
    pursuer: Policy,
    scripted: Policy,
    starts: Sequence[Start],
    budget: SearchBudget,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """The best plan found from each start (NaN row: the scripted evader's own game was not
    beaten) and its score, by the cross-entropy method (see the module's docstring)."""
    s, k, pop = len(starts), budget.segments, budget.population
    horizon = budget.horizon or config.max_cycles
    poses = start_poses(config, list(starts))
    n_elite = max(2, round(budget.elite * pop))

    def play(plans: np.ndarray, rows: np.ndarray) -> np.ndarray:
        games = rollouts(config, pursuer, scripted, poses[rows], plans, horizon, budget.arenas)
        return score(config, *games)

    best = np.full((s, k), np.nan)
    best_score = play(best, np.arange(s))  # the scripted evader's own games
    elites, elite_scores = np.zeros((s, 0, k)), np.zeros((s, 0))
    mean, std = np.zeros((s, k)), np.ones((s, k))
    constant = np.repeat(np.linspace(-1.0, 1.0, min(5, pop))[:, None], k, axis=1)
    for it in range(budget.iterations):
        if it == 0:  # uniform plans, the constant turns among them
            draw = rng.uniform(-1.0, 1.0, (s, pop, k))
            draw[:, : len(constant)] = constant
        else:
            draw = np.clip(mean[:, None] + std[:, None] * rng.standard_normal((s, pop, k)), -1, 1)
        live = np.flatnonzero(best_score < settled(config))
        if not len(live):
            break
        rows = np.repeat(live, pop)
        scores = np.full((s, pop), -np.inf)
        scores[live] = play(draw[live].reshape(-1, k), rows).reshape(len(live), pop)
        pool = np.concatenate([elites, draw], axis=1)
        pool_scores = np.concatenate([elite_scores, scores], axis=1)
        order = np.argsort(-pool_scores, axis=1, kind="stable")[:, :n_elite]
        elites = np.take_along_axis(pool, order[..., None], axis=1)
        elite_scores = np.take_along_axis(pool_scores, order, axis=1)
        mean = elites.mean(axis=1)
        std = np.maximum(elites.std(axis=1), 0.05)
        better = elite_scores[:, 0] > best_score
        best[better], best_score[better] = elites[better, 0], elite_scores[better, 0]
    return best.astype(np.float32).astype(np.float64), best_score


class SearchEvader(Agent):
    """The evader playing the plans found against ``pursuer``: each game's start is
    identified from the evader's first observation, then its plan is played by step count
    (the scripted evader after the plan's horizon, or throughout where its own game was not
    beaten). ``plan(starts)`` searches the starts it has no plan for yet. A start without a
    plan is played by the scripted evader, or raises ``KeyError`` with ``strict``."""

    name = "search"

    def __init__(
        self,
        config: GameConfig,
        pursuer: Policy,
        scripted: Policy,
        budget: SearchBudget | None = None,
        seed: int = 0,
        strict: bool = False,
    ) -> None:
        if config.realistic:
            raise ValueError("the search plays the ideal game (batched arenas): no realism options")
        if config.n_pursuers != 1 or config.n_evaders != 1:
            raise ValueError("the search evader plays the 1v1 game")
        super().__init__(config, role="evader")
        self.pursuer, self.scripted = pursuer, scripted
        self.budget = budget or SearchBudget()
        self.horizon = self.budget.horizon or config.max_cycles
        self.rng = np.random.default_rng(seed)
        self.strict = strict
        self.keys = np.zeros((0, len(KEY)))
        self.plans = np.zeros((0, self.budget.segments))
        self.scores = np.zeros(0)
        self.search_s = 0.0
        self.begin_game()

    def plan(self, starts: Sequence[Start]) -> float:
        """Search the plans of ``starts`` not planned yet; returns the seconds it took."""
        t0 = time.perf_counter()
        starts = list(starts)
        keys = first_keys(self.config, starts) if starts else np.zeros((0, len(KEY)))
        new = [i for i, key in enumerate(keys) if self._find(key) is None]
        fresh = list({tuple(keys[i]): i for i in new}.values())  # a start once
        if fresh:
            plans, scores = cem_plans(
                self.config, self.pursuer, self.scripted, [starts[i] for i in fresh],
                self.budget, self.rng,
            )  # fmt: skip
            self.keys = np.concatenate([self.keys, keys[fresh]])
            self.plans = np.concatenate([self.plans, plans])
            self.scores = np.concatenate([self.scores, scores])
        seconds = time.perf_counter() - t0
        self.search_s += seconds
        return seconds

    def _find(self, key: np.ndarray) -> int | None:
        """The planned start whose first observation is ``key`` (None: none)."""
        row = int(self.match(key[None])[0])
        return None if row < 0 else row

    def match(self, keys: np.ndarray) -> np.ndarray:
        """The planned start of each of ``keys`` (rows of first-observation entries
        ``KEY``): its index in ``plans``, -1 for none within ``MATCH_TOLERANCE``."""
        if not len(self.keys):
            return np.full(len(keys), -1, dtype=np.intp)
        diff = np.abs(np.asarray(keys, dtype=np.float64)[:, None] - self.keys[None])
        diff[..., _ANGLES] = np.abs(wrap(diff[..., _ANGLES]))
        gap = diff.max(axis=2)
        best = gap.argmin(axis=1)
        return np.where(gap[np.arange(len(keys)), best] <= MATCH_TOLERANCE, best, -1)

    def begin_game(self) -> None:
        self._row: int | None = None
        self._k = 0
        self._scripted = False

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        if self._k == 0:
            row = self._find(np.asarray(obs, dtype=np.float64)[KEY])
            if row is None and self.strict:
                raise KeyError(
                    "the search evader has no plan for this start (its first observation "
                    f"{np.asarray(obs)[KEY].tolist()}): call plan(starts) first"
                )
            self._row = row
            self._scripted = row is None or bool(np.isnan(self.plans[row]).any())
        k, self._k = self._k, self._k + 1
        if self._scripted or k >= self.horizon:
            return float(self.scripted(obs))
        assert self._row is not None
        return float(self.plans[self._row, min(k // self.segment_steps, self.budget.segments - 1)])

    @property
    def segment_steps(self) -> int:
        """Steps of each of a plan's segments (the last may be shorter)."""
        return -(-self.horizon // self.budget.segments)

    def agreement(self, starts: Sequence[Start], games: Sequence[Any]) -> float:
        """The fraction of ``games`` (``benchmarks.evaluate`` records, one per start of
        ``starts``) that ended as the search's rollout of the plan played did (a win, a time
        out, a capture, the arena left): the plan found is the plan played."""
        if not len(starts):
            return float("nan")
        rows = [self._find(key) for key in first_keys(self.config, starts)]
        same = 0
        for row, game in zip(rows, games, strict=True):
            played = game["outcomes"]["evader_0"]["outcome"]
            if row is not None:
                same += int(self.scores[row]) == _CLASS[played]
        return same / len(starts)

    def summary(self) -> dict[str, Any]:
        """How the plans' games ended in the search (starts by result class) and how many
        play the scripted evader (its own game not beaten)."""
        s = self.scores
        return {
            "starts": len(s),
            "wins": int((s >= 3).sum()),
            "time_outs": int(((s >= 2) & (s < 3)).sum()),
            "captured": int(((s >= 1) & (s < 2)).sum()),
            "left": int((s < 1).sum()),
            "scripted_kept": int(np.isnan(self.plans).any(axis=1).sum()),
        }
