"""The fuzzy actor-critic (FACL) of the paper: Algorithm 1, Eqs 14-18.

Actor and critic are zero-order TSK systems (``agents.fuzzy``) over the same inputs and
sets (Fig. 18): five triangular sets per input, product t-norm, centre-average output. Each
step, with phi the normalised firing strengths of x(k)::

    u(k)    = sum_l phi_l chi_l                (Eq. 8)        the actor's output
    u'(k)   = u(k) + n,  n ~ N(0, sigma)                      exploration; clipped to [-1, 1]
    V(k)    = sum_l phi_l zeta_l                (Eq. 9)        the critic's prediction
    Delta   = r(k+1) + gamma V(k+1) - V(k)      (Eq. 14)       V(k+1) at x(k+1) on every step
    zeta_l += alpha Delta phi_l                 (Eqs 15-16)
    chi_l  += beta Delta (u'(k) - u(k)) / sigma phi_l   (Eqs 17-18)

Terminal handling (``terminal``): Algorithm 1 has no terminal case, so V(k+1) is the
critic's value at x(k+1) on every step, the game's last included (``"bootstrap"``, the
default). ``"zero"`` sets V(k+1) = 0 when the game ends (the usual episodic target; Eq. 45's
rewards are never negative, so it makes capturing worth less than continuing).

Sigma (``sigma``, the exploration noise's standard deviation) is not given by the paper. The
defaults, sigma = 1.0 and ``terminal="bootstrap"``, were chosen from the sensitivity table of
``python -m benchmarks.paper --sensitivity`` (sigma in 0.1-2 x both terminal handlings, 10
seeds each; README, "Reproducing the paper"): with sigma = 0.2 and V(k+1) = 0 at game ends
(the former defaults) the centre consequent chi[ZE,ZE], which steers the test start, drifts
to either sign and the test-start capture point splits over seeds.

Schedule (Section 7): ``critic_games`` games training the critic only, then ``games`` games
with both. The faithful pursuer (``FACL``) keeps the paper's inputs (eps, eps_dot), spans
([-2, 2] rad, [-1.5, 1.5] rad/s), Table 3 and r(k+1) of Eq. 45 computed from the observed
distances. ``ImprovedFACL`` changes only what is documented on it.

Hot path: the partitions are Ruspini (memberships sum to 1), so at most two sets per input
fire; ``act`` and ``learn`` touch the four firing rules with plain floats.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np

from agents.base import Agent, check_counter, check_types
from agents.fuzzy import FuzzySystem, Partition
from agents.registry import register
from twocars.config import GameConfig
from twocars.observation import PAPER_INPUTS, index
from twocars.rewards import ObservedReinforcement

TABLE_3 = np.array(
    [
        [1.5000, 1.0000, 0.5000, 0.2500, 0.2500],
        [1.0000, 0.5000, 0.2500, 0.2500, 0.1250],
        [1.5000, 1.0000, 0.0, -1.0000, -1.5000],
        [-0.1250, -0.2500, -0.2500, -0.5000, -1.0000],
        [-0.2500, -0.2500, -0.5000, -1.0000, -1.5000],
    ]
)
"""The paper's initial consequents chi (rows: angle NB..PB; columns: angle rate NB..PB)."""

TABLE_4 = np.array(
    [
        [1.3592, 0.9442, 0.6582, 0.7440, 0.2500],
        [0.9783, 0.4072, 2.2847, 2.2105, 0.1250],
        [1.4988, 0.4933, -0.3137, -0.4743, -1.4989],
        [-0.1250, -1.7160, -1.9857, -0.4134, -0.9737],
        [-0.2500, -0.7555, -0.6608, -0.9753, -1.3260],
    ]
)
"""The paper's consequents after learning (for comparison only)."""

INITIAL_TABLES = ("table3", "table3_reversed", "zeros", "seek")
TERMINALS = ("bootstrap", "zero")
"""V(k+1) at a game's end: the critic's value at x(k+1) (Algorithm 1 as written), or 0."""


@dataclass(frozen=True)
class FACLParams:
    """Hyper-parameters of the fuzzy actor-critic (paper values by default)."""

    inputs: tuple[str, ...] = PAPER_INPUTS
    """Observation entries fed to actor and critic (Section 7: the angle and its rate)."""
    spans: tuple[tuple[float, float], ...] = ((-2.0, 2.0), (-1.5, 1.5))
    """Span of the set peaks per input (Fig. 18); the outer sets saturate beyond."""
    n_sets: int = 5
    """Sets per input: NB, NS, ZE, PS, PB."""
    alpha: float = 0.1
    """Critic learning rate (Eq. 15)."""
    beta: float = 0.01
    """Actor learning rate (Eq. 17)."""
    gamma: float = 0.95
    """Forgetting factor (Eq. 14)."""
    sigma: float = 1.0
    """Exploration noise's standard deviation (not given by the paper: chosen from the
    sensitivity table, see the module docstring)."""
    terminal: str = "bootstrap"
    """V(k+1) at a game's last step (Eq. 14): 'bootstrap' (the critic's value at x(k+1),
    as Algorithm 1 is written) or 'zero' (V(k+1) = 0 when the game ends)."""
    critic_games: int = 100
    """Games at the start of training in which only the critic learns."""
    games: int = 1000
    """Games with actor and critic learning, after the critic-only ones."""
    reward: str = "eq45"
    """'eq45': r(k+1) of Eq. 45 from the observed distances (faithful); 'env': the env's
    reward (adds the terminal outcome terms)."""
    initial: str = "table3"
    """Initial actor: 'table3' (the paper's), 'table3_reversed' (its rate columns in reverse
    order), 'zeros', or 'seek' (an evader's: turn to the first input at full rate)."""

    def __post_init__(self) -> None:
        check_types(self)
        if len(self.inputs) != len(self.spans) or not self.inputs:
            raise ValueError(f"inputs {self.inputs} and spans {self.spans} must pair up")
        index(*self.inputs)  # names must exist
        for name in ("alpha", "beta", "sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if self.n_sets < 2 or self.critic_games < 0 or self.games < 0:
            raise ValueError("n_sets >= 2, critic_games >= 0 and games >= 0 are required")
        if self.reward not in ("eq45", "env"):
            raise ValueError(f"reward must be 'eq45' or 'env', got {self.reward!r}")
        if self.terminal not in TERMINALS:
            raise ValueError(f"terminal must be one of {TERMINALS}, got {self.terminal!r}")
        if self.initial not in INITIAL_TABLES:
            raise ValueError(f"initial must be one of {INITIAL_TABLES}, got {self.initial!r}")
        if self.initial.startswith("table3") and (len(self.inputs) != 2 or self.n_sets != 5):
            raise ValueError("Table 3 is a 5 x 5 table over two inputs")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FACLParams:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown FACL hyper-parameters {unknown}; valid: {sorted(known)}")
        d = dict(d)
        if "inputs" in d:
            d["inputs"] = tuple(d["inputs"])
        if "spans" in d:
            d["spans"] = tuple(tuple(s) for s in d["spans"])
        return cls(**d)


@register("facl")
class FACL(Agent):
    """The paper's fuzzy actor-critic learner (pursuer by default; also an evader)."""

    name = "facl"
    training = "online"
    batched = True
    benchmark_roles = ("pursuer", "evader")  # it learns either side
    defaults: ClassVar[dict[str, Any]] = {}
    evader_defaults: ClassVar[dict[str, Any]] = {
        "inputs": ("target_angle", "eps"),
        "spans": ((-2.0, 2.0), (-math.pi, math.pi)),
        "reward": "env",
        "initial": "seek",
        "sigma": 0.2,  # the learning evader keeps the settings it was measured with
        "terminal": "zero",
    }

    def __init__(
        self, config: GameConfig, role: str = "pursuer", seed: int | None = None, **params: Any
    ) -> None:
        super().__init__(config, role)
        base = dict(self.evader_defaults) if role == "evader" else {}
        self.params = FACLParams.from_dict({**self.defaults, **base, **params})
        p = self.params
        if role == "evader" and p.reward == "eq45":
            raise ValueError("Eq. 45 rewards a pursuer; a learning evader uses reward='env'")
        self.partitions = tuple(Partition(lo, hi, p.n_sets) for lo, hi in p.spans)
        self._idx = [int(i) for i in index(*p.inputs)]
        shape = tuple(part.n for part in self.partitions)
        if p.initial == "table3":
            chi = TABLE_3.copy()
        elif p.initial == "table3_reversed":
            chi = TABLE_3[:, ::-1].copy()
        elif p.initial == "seek":
            c = self.partitions[0].centres
            chi = np.broadcast_to(-np.sign(c)[(...,) + (None,) * (len(shape) - 1)], shape).copy()
        else:
            chi = np.zeros(shape)
        self.chi = chi.reshape(-1).tolist()  # actor consequents (Eq. 8), row-major
        self.zeta = [0.0] * len(self.chi)  # critic consequents (Eq. 9), zero (Algorithm 1)
        self._strides = [int(np.prod(shape[i + 1 :])) for i in range(len(shape))]
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        # act()'s exploration noise by its inputs, until learn() takes it: one agent may
        # drive several cars (shared parameters), each acting before any learns
        self._drawn: dict[tuple[float, ...], float] = {}
        self.games_played = 0
        self.actor_learning = p.critic_games == 0
        cfg = config
        self._eq45 = ObservedReinforcement(cfg)  # Eqs 42-45 from observations

    # ---- fuzzy inference on the firing rules -----------------------------------------------
    def _rules(self, obs: np.ndarray) -> tuple[list[int], list[float]]:
        """The rules that fire for ``obs`` and their normalised strengths phi."""
        rules, strengths = [0], [1.0]
        for part, i, stride in zip(self.partitions, self._idx, self._strides, strict=True):
            k, w = part.locate(float(obs[i]))
            rules = [r + k * stride for r in rules] + [r + (k + 1) * stride for r in rules]
            strengths = [s * (1.0 - w) for s in strengths] + [s * w for s in strengths]
        return rules, strengths  # product t-norm; Ruspini sets: already normalised

    def rules_batch(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``_rules`` for each row of ``obs`` (k, SIZE): rule indices and strengths phi,
        both (k, 2 ** inputs), in the same order."""
        obs = np.asarray(obs)
        rules = np.zeros((len(obs), 1), dtype=np.int64)
        phi = np.ones((len(obs), 1))
        for part, i, stride in zip(self.partitions, self._idx, self._strides, strict=True):
            k, w = part.locate_many(obs[:, i])
            k, w = k[:, None] * stride, w[:, None]
            rules = np.concatenate([rules + k, rules + k + stride], axis=1)
            phi = np.concatenate([phi * (1.0 - w), phi * w], axis=1)
        return rules, phi

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy steering (u of Eq. 8, clipped) for a batch of observations (k, SIZE)."""
        rules, phi = self.rules_batch(obs)
        return np.clip((phi * np.asarray(self.chi)[rules]).sum(axis=1), -1.0, 1.0)

    def output(self, obs: np.ndarray) -> float:
        """u(x) of Eq. 8, unclipped."""
        rules, phi = self._rules(obs)
        chi = self.chi
        return sum(p * chi[r] for r, p in zip(rules, phi, strict=True))

    def value(self, obs: np.ndarray) -> float:
        """V(x) of Eq. 9."""
        rules, phi = self._rules(obs)
        zeta = self.zeta
        return sum(p * zeta[r] for r, p in zip(rules, phi, strict=True))

    # ---- the agent interface -----------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)
        self._noise = []

    def _gauss(self) -> float:
        if not self._noise:
            self._noise = self._rng.standard_normal(4096).tolist()
        return self._noise.pop()

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        u = self.output(obs)
        if explore:
            n = self.params.sigma * self._gauss()
            if len(self._drawn) > 64:  # acts that no learn() followed (evaluation)
                self._drawn.clear()
            self._drawn[tuple(float(obs[i]) for i in self._idx)] = n
            u += n
        return -1.0 if u < -1.0 else 1.0 if u > 1.0 else u

    def begin_game(self) -> None:
        self._drawn.clear()

    def set_budget(self, games: int) -> None:
        """The paper's schedule scaled: 1 critic-only game in 11, then actor and critic."""
        critic = round(games / 11)
        self.params = replace(self.params, critic_games=critic, games=games - critic)
        self.actor_learning = self.games_played >= critic

    def end_game(self) -> None:
        """Count a finished training game; the actor starts learning after critic_games."""
        self.games_played += 1
        self.actor_learning = self.games_played >= self.params.critic_games

    def learn(
        self,
        obs: np.ndarray,
        action: float,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        p = self.params
        rules, phi = self._rules(obs)
        zeta, chi = self.zeta, self.chi
        v = sum(f * zeta[r] for r, f in zip(rules, phi, strict=True))
        zero = terminated and p.terminal == "zero"
        v_next = 0.0 if zero else self.value(next_obs)  # Eq. 14 (Algorithm 1: every step)
        r = self._eq45(obs, next_obs) if p.reward == "eq45" else reward  # Eqs 42-45
        delta = r + p.gamma * v_next - v  # Eq. 14
        for j, f in zip(rules, phi, strict=True):
            zeta[j] += p.alpha * delta * f  # Eqs 15-16
        if self.actor_learning:
            x = tuple(float(obs[i]) for i in self._idx)
            if x in self._drawn:
                n = self._drawn.pop(x)  # the exploration noise of act() (the steering may clip)
            else:
                n = action - sum(f * chi[r] for r, f in zip(rules, phi, strict=True))
            step = p.beta * delta * n / p.sigma
            for j, f in zip(rules, phi, strict=True):
                chi[j] += step * f  # Eqs 17-18

    # ---- inspection and saving -----------------------------------------------------------
    @property
    def actor_table(self) -> np.ndarray:
        return np.array(self.chi).reshape(tuple(part.n for part in self.partitions))

    @property
    def critic_table(self) -> np.ndarray:
        return np.array(self.zeta).reshape(tuple(part.n for part in self.partitions))

    def actor_system(self) -> FuzzySystem:
        """The actor as a general ``FuzzySystem`` (for surfaces and export)."""
        return FuzzySystem(self.partitions, self.actor_table)

    def hyperparameters(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.params).items()}

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "chi": self.actor_table,
            "zeta": self.critic_table,
            "games_played": np.array(self.games_played),
        }

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        shape = self.actor_table.shape
        for key in ("chi", "zeta"):
            a = arrays[key]
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"{key} must be a finite array of shape {shape}, got {a.shape}")
        self.chi = arrays["chi"].astype(np.float64).reshape(-1).tolist()
        self.zeta = arrays["zeta"].astype(np.float64).reshape(-1).tolist()
        self.games_played = check_counter("games_played", arrays["games_played"])
        self.actor_learning = self.games_played >= self.params.critic_games


@register("facl_improved")
class ImprovedFACL(FACL):
    """FACL with inputs the game can be won with (documented beside the faithful one).

    The paper's angle rate eps_dot = theta_dot - lambda_dot mixes the pursuer's own turning
    into the line of sight's rate lambda_dot; a PD law on (eps, eps_dot) captures at most
    about 80% of the capturable starts here, while proportional navigation, a law on (eps,
    lambda_dot), captures them all. So the improved variant's inputs are (eps, los_rate),
    with spans where the game lives ([-1, 1] rad; [-0.2, 0.2] rad/s: both turn rates are
    about 0.2 rad/s). Its initial table is Table 3 with the rate columns reversed (lambda_dot
    is about -eps_dot when the pursuer flies straight). The learning rule, rates, reward and
    schedule are the paper's. It keeps sigma = 0.2 and V(k+1) = 0 at game ends, the settings
    its figures were measured with (the faithful defaults were chosen for ``facl``'s inputs;
    its own untrained table already captures at the optimal point from the test start)."""

    name = "facl_improved"
    defaults: ClassVar[dict[str, Any]] = {
        "inputs": ("eps", "los_rate"),
        "spans": ((-1.0, 1.0), (-0.2, 0.2)),
        "initial": "table3_reversed",
        "sigma": 0.2,
        "terminal": "zero",
    }
