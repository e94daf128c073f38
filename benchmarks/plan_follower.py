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

from benchmarks.search_evader import _ANGLES, _KEY, MATCH_TOLERANCE, SearchEvader
from twocars.observation import wrap
from twocars.policies import steer_many


class PlanFollower:
    """``planner``'s plans (those searched so far) as a batched, clocked evader law."""

    def __init__(self, planner: SearchEvader) -> None:
        self.keys, self.plans = planner.keys.copy(), planner.plans.copy()
        self.scripted = planner.scripted
        self.horizon, self.segments = planner.horizon, planner.budget.segments
        self.seg_len = -(-self.horizon // self.segments)
        self.own_game = np.isnan(self.plans).any(axis=1)  # the scripted evader's
        self._plan_of = np.zeros(0, dtype=np.intp)  # each arena's plan (-1: none)

    def match(self, obs: np.ndarray) -> np.ndarray:
        """The plan of each first observation (rows of ``obs``): its start's, -1 for none."""
        if not len(self.keys):
            return np.full(len(obs), -1, dtype=np.intp)
        diff = np.abs(obs[:, None, _KEY].astype(np.float64) - self.keys[None])
        diff[..., _ANGLES] = np.abs(wrap(diff[..., _ANGLES]))
        gap = diff.max(axis=2)
        best = gap.argmin(axis=1)
        return np.where(gap[np.arange(len(obs)), best] <= MATCH_TOLERANCE, best, -1)

    def batch_clocked(self, obs: np.ndarray, rows: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """The steering of arenas ``rows`` (their evader's observations ``obs``, their games'
        ``steps`` so far): the plans recognised at step 0 followed by step."""
        if len(rows) and len(self._plan_of) <= rows.max():
            grown = np.full(int(rows.max()) + 1, -1, dtype=np.intp)
            grown[: len(self._plan_of)] = self._plan_of
            self._plan_of = grown
        first = steps == 0
        if first.any():
            self._plan_of[rows[first]] = self.match(obs[first])
        plan = self._plan_of[rows]
        planned = (plan >= 0) & (steps < self.horizon)
        planned[planned] = ~self.own_game[plan[planned]]
        out = np.zeros(len(rows))
        if planned.any():
            segment = np.minimum(steps[planned] // self.seg_len, self.segments - 1)
            out[planned] = self.plans[plan[planned], segment]
        if not planned.all():
            out[~planned] = steer_many([self.scripted], obs[~planned][:, None])[:, 0]
        return out

    def __call__(self, obs: np.ndarray) -> float:
        raise TypeError(
            "PlanFollower plays on batched arenas by the game's clock "
            "(steer_many(..., steps=game.steps), as twocars.sb3.BatchedVecEnv does); in the "
            "single env play its SearchEvader"
        )
