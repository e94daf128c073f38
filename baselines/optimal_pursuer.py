"""The ``optimal`` pursuer: it plays the reference, the time-optimal interception of the
paper's evader (``baselines.optimal``) in 1v1, and the pursuers' best routes against the
evaders (``baselines.team``) with more cars."""

from __future__ import annotations

import math

import numpy as np

from agents.base import Agent
from agents.registry import register
from baselines.optimal import Interception, evader_path, inside_path, intercept
from baselines.team import Route, team_plan
from twocars.config import GameConfig
from twocars.observation import index
from twocars.policies import turn_toward

_X, _Y, _H, _XR, _YR, _PSI, _EPS = (
    int(i) for i in index("x", "y", "heading", "x_rel", "y_rel", "psi", "eps")
)


@register("optimal")
class OptimalPursuer(Agent):
    """The time-optimal pursuer: predicts the paper's evader, plans the earliest
    interception (``intercept``) and plays it. Every step it checks the evader against the
    prediction and re-plans when it strays; otherwise the plan's remainder is still the
    optimal plan (Bellman), so it is kept rather than searched again.

    1v1, it sees the evader in its observation. With more cars a pursuer observes only its
    nearest evader, so this agent plans on the whole game (``sees_state``: the game loop
    hands it ``env.state()``, the true poses): the pursuers' best routes (``team_plan``:
    each takes one evader, or two in turn, by time-optimal interceptions), a pursuer
    without a route pursuing the evader it observes. It re-plans when a car leaves the
    game or an evader strays. Driving several cars, it tells
    them apart by their observed own position."""

    name = "optimal"
    needs_opponent = "scripted"  # it predicts the paper's evader; others cost a re-plan a step
    benchmark_roles = ("pursuer",)
    sees_state = True

    def __init__(self, config: GameConfig, role: str = "pursuer") -> None:
        reason = self.unsupported(config, role)
        if reason:
            raise ValueError(reason)
        super().__init__(config, role)
        self._team_game = config.n_pursuers > 1 or config.n_evaders > 1
        self.begin_game()

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        if role != "pursuer":
            return "the optimal agent is a pursuer"
        if config.target is None:
            return "the optimal agent needs the paper's game with its target-seeking evader"
        return None

    def begin_game(self) -> None:
        self._path: tuple[np.ndarray, np.ndarray, bool] | None = None
        self._k = 0  # steps since the path was predicted
        self._plan: Interception | None = None
        self._plan_k = 0  # the step of the path at which the plan was made
        self._state: np.ndarray | None = None  # N players: the cars' (x, y, heading, alive)
        self._paths: dict[int, tuple[np.ndarray, np.ndarray, bool]] = {}  # evader -> path
        self._plans: dict[int, Route] = {}  # pursuer -> its route

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        if self._team_game:
            return self._act_in_team(obs)
        x, y, th = float(obs[_X]), float(obs[_Y]), float(obs[_H])
        c, s = math.cos(th), math.sin(th)
        xr, yr = float(obs[_XR]), float(obs[_YR])
        ex, ey = x + c * yr - s * xr, y + s * yr + c * xr  # x' is to the left of the heading
        strayed = self._predict(ex, ey, th + float(obs[_PSI]))
        if strayed or self._plan is None or not self._plan.capturable:
            xs, ys, reached = self._path  # type: ignore[misc]
            self._plan = intercept(self.config, (x, y, th), (xs[self._k :], ys[self._k :], reached))
            self._plan_k = self._k
        return self._plan.steering(self._k - self._plan_k)

    def _predict(self, ex: float, ey: float, eth: float) -> bool:
        """Advance along the predicted path; re-simulate it (True) if the evader strayed."""
        if self._path is not None:
            self._k += 1
            xs, ys, _ = self._path
            if (
                self._k < len(xs)
                and math.hypot(xs[self._k] - ex, ys[self._k] - ey) < self._tolerance
            ):
                return False
        self._path, self._k = evader_path(self.config, (ex, ey, eth)), 0
        return True

    @property
    def _tolerance(self) -> float:
        return 0.05 + 3.0 * self.config.position_noise  # camera noise is no stray

    # ---- N players ----------------------------------------------------------------------
    def see_state(self, state: np.ndarray) -> None:
        """The whole game (``twocars.schema.state_vector``), after the reset and after every
        step: advance the plans a step, re-planning if an evader left the game or strayed."""
        if not self._team_game:
            return  # 1v1: the observation holds all it needs (and its camera noise)
        cars = len(self.config.agents)
        state = np.asarray(state, dtype=np.float64)[: 4 * cars].reshape(cars, 4)
        previous, self._state = self._state, state
        self._k += 1
        n_p = self.config.n_pursuers
        alive = state[:, 3] > 0.5
        if previous is None or not np.array_equal(alive, previous[:, 3] > 0.5):
            self._replan()
            return
        for j, (xs, ys, _) in self._paths.items():
            x, y = state[n_p + j, :2]
            if self._k >= len(xs) or math.hypot(xs[self._k] - x, ys[self._k] - y) > self._tolerance:
                self._replan()
                return

    def _replan(self) -> None:
        """Plan from the current state: the best routes of the live pursuers against the
        live evaders (``baselines.team.team_plan``)."""
        state, n_p = self._state, self.config.n_pursuers
        assert state is not None
        alive = state[:, 3] > 0.5
        pursuers = [i for i in range(n_p) if alive[i]]
        evaders = [j for j in range(self.config.n_evaders) if alive[n_p + j]]
        poses = [(float(x), float(y), float(h)) for x, y, h in state[:, :3]]
        self._k, self._plans, self._paths = 0, {}, {}
        if not pursuers or not evaders:
            return
        team = team_plan(
            self.config, [poses[i] for i in pursuers], [poses[n_p + j] for j in evaders]
        )
        self._paths = {j: inside_path(self.config, poses[n_p + j]) for j in evaders}
        for i, route in zip(pursuers, team.routes, strict=True):
            if route is not None:
                self._plans[i] = route

    def _act_in_team(self, obs: np.ndarray) -> float:
        state = self._state
        if state is None:
            raise ValueError(
                "the optimal agent plans N-player games on the whole game: the game loop "
                "must hand it env.state() (see_state) before the cars act, as "
                "agents.loop.play_game does for agents declaring sees_state"
            )
        live = [i for i in range(self.config.n_pursuers) if state[i, 3] > 0.5]
        x, y = float(obs[_X]), float(obs[_Y])
        car = min(live, key=lambda i: math.hypot(state[i, 0] - x, state[i, 1] - y))
        plan = self._plans.get(car)
        if plan is None:  # no route of its own: pursuit of the evader it observes
            return turn_toward(float(obs[_EPS]), self.config.pursuer_turn_rate, self.config.dt)
        return plan.steering(self._k)
