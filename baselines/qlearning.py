"""Tabular Q-learning over a discretisation of the fuzzy controller's inputs.

The paper's argument for fuzzy control is that tables over discretised states and actions
proliferate (Section 1). This baseline makes the comparison concrete:

- state: each input (by default the paper's eps and eps_dot) cut into ``bins`` equal cells
  over the same spans as the fuzzy sets (Fig. 18), values beyond the span in the end cells;
- actions: ``n_actions`` evenly spaced steering values over [-1, 1];
- epsilon-greedy exploration, epsilon falling linearly from ``epsilon_start`` to
  ``epsilon_end`` over the training budget (and the learning rate, if ``alpha_end`` is set,
  from ``alpha`` to it); greedy ties (unvisited cells) go to the
  gentlest steering;
- the same reinforcement (Eq. 45 from the observed distances) and discount (0.95), the
  update ``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))`` (0 after the end).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from agents.base import Agent, check_counter, check_types
from agents.registry import register
from twocars.config import GameConfig
from twocars.observation import index
from twocars.rewards import ObservedReinforcement


@dataclass(frozen=True)
class QParams:
    """Hyper-parameters of the Q-learning baseline."""

    inputs: tuple[str, ...] = ("eps", "eps_dot")
    """Observation entries discretised into the state (the fuzzy controller's by default)."""
    spans: tuple[tuple[float, float], ...] = ((-2.0, 2.0), (-1.5, 1.5))
    """Range cut into cells per input (the fuzzy sets' spans, Fig. 18)."""
    bins: int = 7
    """Cells per input."""
    n_actions: int = 5
    """Steering values, evenly spaced over [-1, 1]."""
    alpha: float = 0.1
    alpha_end: float | None = None
    """Learning rate at the end of the budget: alpha falls linearly to it over ``games``
    games, as epsilon does (None: alpha throughout)."""
    gamma: float = 0.95
    epsilon_start: float = 0.3
    epsilon_end: float = 0.01
    games: int = 1100
    """Games over which epsilon falls (the fuzzy actor-critic's budget by default)."""
    reward: str = "eq45"
    """'eq45': Eq. 45 from the observed distances; 'env': the env's reward."""

    def __post_init__(self) -> None:
        check_types(self)
        if len(self.inputs) != len(self.spans) or not self.inputs:
            raise ValueError(f"inputs {self.inputs} and spans {self.spans} must pair up")
        index(*self.inputs)
        if self.bins < 1 or self.n_actions < 2:
            raise ValueError(
                f"bins >= 1 and n_actions >= 2 are required, got {self.bins}, {self.n_actions}"
            )
        if not (0 < self.alpha <= 1 and 0 <= self.gamma < 1):
            raise ValueError(
                f"alpha in (0, 1] and gamma in [0, 1) are required, got {self.alpha}, {self.gamma}"
            )
        if self.alpha_end is not None and not 0 < self.alpha_end <= self.alpha:
            raise ValueError(f"alpha_end must be in (0, alpha], got {self.alpha_end}")
        if not 0 <= self.epsilon_end <= self.epsilon_start <= 1:
            raise ValueError("0 <= epsilon_end <= epsilon_start <= 1 is required")
        if self.reward not in ("eq45", "env"):
            raise ValueError(f"reward must be 'eq45' or 'env', got {self.reward!r}")


@register("qlearning")
class QLearning(Agent):
    """Epsilon-greedy tabular Q-learning (see the module docstring)."""

    name = "qlearning"
    training = "online"
    batched = True
    benchmark_roles = ("pursuer", "evader")  # it learns either side

    def __init__(
        self, config: GameConfig, role: str = "pursuer", seed: int | None = None, **params: Any
    ):
        super().__init__(config, role)
        if role == "evader":
            params = {
                "inputs": ("target_angle", "eps"),
                "spans": ((-2.0, 2.0), (-math.pi, math.pi)),
                "reward": "env",
                **params,
            }
        for key in ("inputs", "spans"):
            if key in params:
                params[key] = tuple(tuple(v) if isinstance(v, list) else v for v in params[key])
        known = {f.name for f in fields(QParams)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ValueError(
                f"unknown Q-learning hyper-parameters {unknown}; valid: {sorted(known)}"
            )
        self.params = QParams(**params)
        if role == "evader" and self.params.reward == "eq45":
            raise ValueError("Eq. 45 rewards a pursuer; a learning evader uses reward='env'")
        p = self.params
        self._idx = [int(i) for i in index(*p.inputs)]
        self.levels = np.linspace(-1.0, 1.0, p.n_actions)
        self._levels = self.levels.tolist()
        self._per_unit = (p.n_actions - 1) / 2.0  # levels per unit of steering
        # greedy ties (an unvisited cell) go to the gentlest steering, straight ahead first
        self._order = sorted(range(p.n_actions), key=lambda a: abs(self._levels[a]))
        n_states = p.bins ** len(p.inputs)
        self.q = [[0.0] * p.n_actions for _ in range(n_states)]
        self._rng = np.random.default_rng(seed)
        self._uniform: list[float] = []
        self.games_played = 0
        self._eq45 = ObservedReinforcement(config)  # Eqs 42-45 from observations

    # ---- the table ----------------------------------------------------------------------
    def state(self, obs: np.ndarray) -> int:
        """The cell of ``obs`` (row-major over the inputs)."""
        s, bins = 0, self.params.bins
        for i, (lo, hi) in zip(self._idx, self.params.spans, strict=True):
            k = int((float(obs[i]) - lo) / (hi - lo) * bins)
            s = s * bins + (0 if k < 0 else bins - 1 if k >= bins else k)
        return s

    def states(self, obs: np.ndarray) -> np.ndarray:
        """``state`` of each row of ``obs`` (k, SIZE)."""
        p = self.params
        s = np.zeros(len(obs), dtype=np.int64)
        for i, (lo, hi) in zip(self._idx, p.spans, strict=True):
            k = np.floor((obs[:, i].astype(np.float64) - lo) / (hi - lo) * p.bins)
            s = s * p.bins + np.clip(k, 0, p.bins - 1).astype(np.int64)
        return s

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy steering for a batch of observations (k, SIZE), ties as ``act``."""
        q = np.asarray(self.q)[self.states(np.asarray(obs))][:, self._order]
        return self.levels[np.asarray(self._order)[q.argmax(axis=1)]]

    @property
    def epsilon(self) -> float:
        p = self.params
        frac = min(self.games_played / max(p.games, 1), 1.0)
        return p.epsilon_start + (p.epsilon_end - p.epsilon_start) * frac

    @property
    def alpha(self) -> float:
        """The learning rate now: ``alpha``, falling to ``alpha_end`` (if set) over ``games``."""
        p = self.params
        if p.alpha_end is None:
            return p.alpha
        frac = min(self.games_played / max(p.games, 1), 1.0)
        return p.alpha + (p.alpha_end - p.alpha) * frac

    def _random(self) -> float:
        if not self._uniform:
            self._uniform = self._rng.random(4096).tolist()
        return self._uniform.pop()

    # ---- the agent interface -----------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)
        self._uniform = []

    def set_budget(self, games: int) -> None:
        self.params = replace(self.params, games=games)

    def end_game(self) -> None:
        self.games_played += 1

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        s = self.state(obs)
        row = self.q[s]
        if explore and self._random() < self.epsilon:
            a = int(self._random() * len(row))
        else:
            a = max(self._order, key=row.__getitem__)
        return self._levels[a]

    def learn(self, obs, action, reward, next_obs, terminated, truncated) -> None:
        p = self.params
        s = self.state(obs)
        # the action index of the steering applied (the nearest of the evenly spaced levels),
        # not the last act()'s, which was another car's when the agent drives several
        a = min(max(round((float(action) + 1.0) * self._per_unit), 0), p.n_actions - 1)
        r = self._eq45(obs, next_obs) if p.reward == "eq45" else reward
        target = r if terminated else r + p.gamma * max(self.q[self.state(next_obs)])
        row = self.q[s]
        row[a] += self.alpha * (target - row[a])

    # ---- saving -------------------------------------------------------------------------
    @property
    def table(self) -> np.ndarray:
        p = self.params
        return np.array(self.q).reshape(*(p.bins,) * len(p.inputs), p.n_actions)

    def hyperparameters(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.params).items()}

    def arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.table, "games_played": np.array(self.games_played)}

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        q = arrays["q"]
        if q.shape != self.table.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be a finite array of shape {self.table.shape}, got {q.shape}")
        self.q = q.reshape(-1, self.params.n_actions).astype(np.float64).tolist()
        self.games_played = check_counter("games_played", arrays["games_played"])
