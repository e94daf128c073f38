"""The planning best response's plans followed on batched arenas, so that a pursuer can train
against them (``benchmarks.population``: the planners join the pool of best responses).

``SearchEvader`` plays its plans in the single env, one game at a time, counting its own steps.
``PlanFollower`` plays the same plans in every arena of a batched game at once: it reads the
game's clock (``twocars.policies.steer_many(..., steps=game.steps)``, which
``twocars.sb3.BatchedVecEnv`` passes), recognises each arena's start from the evader's first
observation (step 0) as ``SearchEvader`` does, and from then on steers the plan's segment for
the arena's step; an arena whose start has no plan, or whose plan is the scripted evader's own
game, or past the plan's horizon, is steered by the scripted evader. The plans stay open loop:
a pursuer trained against them learns to catch those escapes, and the next best response is
searched against it anew.
"""

from __future__ import annotations

import numpy as np

from benchmarks.search_evader import KEY, SearchEvader
from twocars.policies import steer_many


class PlanFollower:
    """``planner``'s plans (those searched so far) as a batched, clocked evader law; its
    starts recognised by ``SearchEvader.match``."""

    def __init__(self, planner: SearchEvader) -> None:
        self.planner = planner
        self._plan_of = np.zeros(0, dtype=np.intp)  # each arena's plan (-1: none)

    def batch_clocked(self, obs: np.ndarray, rows: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """The steering of arenas ``rows`` (their evader's observations ``obs``, their games'
        ``steps`` so far): the plans recognised at step 0 followed by step."""
        if len(rows) and len(self._plan_of) <= rows.max():
            grown = np.full(int(rows.max()) + 1, -1, dtype=np.intp)
            grown[: len(self._plan_of)] = self._plan_of
            self._plan_of = grown
        first = steps == 0
        if first.any():
            self._plan_of[rows[first]] = self.planner.match(obs[first][:, KEY])
        plan, planner = self._plan_of[rows], self.planner
        planned = (plan >= 0) & (steps < planner.horizon)
        planned[planned] = ~np.isnan(planner.plans[plan[planned]]).any(axis=1)  # its own game
        out = np.zeros(len(rows))
        if planned.any():
            last = planner.budget.segments - 1
            segment = np.minimum(steps[planned] // planner.segment_steps, last)
            out[planned] = planner.plans[plan[planned], segment]
        if not planned.all():
            out[~planned] = steer_many([planner.scripted], obs[~planned][:, None])[:, 0]
        return out

    def __call__(self, obs: np.ndarray) -> float:
        raise TypeError(
            "PlanFollower plays on batched arenas by the game's clock "
            "(steer_many(..., steps=game.steps), as twocars.sb3.BatchedVecEnv does); in the "
            "single env play its SearchEvader"
        )
