"""Every parameter of the game, in one typed, frozen config with units.

The defaults are the paper's (Givigi, Schwartz & Lu 2010, Section 7; PAPER_NOTES section 1):
preset ``"paper"``. ``GameConfig.from_kwargs`` and ``make_config`` reject unknown keys and
invalid values with a ``ValueError`` that names the field.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_CARS = 32
"""Most cars in one game (pursuers and evaders together)."""

Point = tuple[float, float]
Rect = tuple[float, float, float, float]


@dataclass(frozen=True)
class GameConfig:
    """The game of two cars with a target, as the paper plays it.

    Lengths are in arena pixels (px), times in seconds (s), angles in radians.
    """

    n_pursuers: int = 1
    """Number of pursuers (>= 1): agents ``pursuer_0`` ... ."""
    n_evaders: int = 1
    """Number of evaders (>= 1): agents ``evader_0`` ... ."""
    pursuer_speed: float = 19.800
    """Pursuer's constant forward speed V_p, px/s (Section 7)."""
    pursuer_turn_rate: float = 0.1969
    """Pursuer's maximum turn rate V_p / R_p, rad/s, reached at |delta| = 1 (Section 7)."""
    evader_speed: float = 11.235
    """Evader's constant forward speed V_e, px/s (Section 7)."""
    evader_turn_rate: float = 0.2285
    """Evader's maximum turn rate V_e / R_e, rad/s (Section 7)."""
    dt: float = 0.09
    """Sampling period: one joint action lasts dt seconds, s (Section 6)."""
    arena: Rect = (11.0, 25.0, 223.0, 202.0)
    """Arena rectangle (x_min, y_min, x_max, y_max), px (Fig. 4; PAPER_NOTES decision)."""
    target: Point | None = (200.0, 113.0)
    """Evader's target (x, y), px, or None for the classic game of two cars (Eq. 25)."""
    capture_radius: float = 10.0
    """Capture distance l of Eq. 24, px. The cars are discs of radius l/2; capture is when
    the discs touch (PAPER_NOTES decision)."""
    target_radius: float = 5.0
    """Radius of the target disc, px: the evader reaches the target when its disc touches
    it, i.e. within l/2 + target_radius of the target's centre (10 px by default)."""
    max_cycles: int = 500
    """Steps before the game is truncated (time out): 500 steps = 45 s by default."""
    capture_reward: float = 1.0
    """Terminal reward to every pursuer when an evader is captured (and minus it to that
    evader)."""
    loss_reward: float = -1.0
    """Terminal reward to a car that leaves the arena, and to every pursuer when an evader
    reaches the target."""
    reward_far: float | None = None
    """Distance at which the 'near' set of Eq. 45 falls to 0, px; None: the arena diagonal."""
    step_reward_weight: float = 1.0
    """Weight of the per-step rewards (Eq. 45 for pursuers, the progress reward for evaders);
    0 leaves the terminal terms alone: a sparse reward, the game's outcome."""
    start_margin: float = 10.0
    """Sampled starts keep every car's centre at least this far inside the walls, px."""
    start_min_distance: float = 30.0
    """Sampled starts keep every pursuer at least this far from every evader, px."""

    # ---- robot realism (Sections 5.2, 6, 8; PAPER_NOTES section 4): all off by default ----
    position_noise: float = 0.0
    """Camera noise: std of the Gaussian error on the observed x and y, px."""
    heading_noise: float = 0.0
    """Camera noise: std of the Gaussian error on the observed headings, rad."""
    dt_jitter: float = 0.0
    """Std of the step's duration around dt, s (Fig. 8: mean 0.09 s, about 0.05-0.19 s)."""
    dt_range: tuple[float, float] = (0.05, 0.19)
    """Bounds of a jittered step's duration, s."""
    packet_loss: float = 0.0
    """Probability that an agent's observation is lost in a step: it acts on its last one."""
    actuator_lag: bool = False
    """First-order speed and turn-rate lag of Tables 1-2 (poles 0.5380/0.3624 pursuer,
    0.5156/0.2243 evader per 0.09 s), gains scaled so that the steady states are the
    Section 7 speeds and turn rates (PAPER_NOTES decision); the cars start at rest."""
    eps_dot_filter: int = 1
    """Running average of eps_dot over this many steps (the experiment's low-pass); 1: none."""

    def __post_init__(self) -> None:
        for name in ("n_pursuers", "n_evaders", "max_cycles", "eps_dot_filter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))  # numpy integers as plain ints
        if self.n_pursuers + self.n_evaders > MAX_CARS:
            raise ValueError(
                f"{self.n_pursuers} pursuers and {self.n_evaders} evaders make "
                f"{self.n_pursuers + self.n_evaders} cars, more than MAX_CARS = {MAX_CARS}: "
                "starts are drawn by rejection (conditions 1-2 hold for a vanishing share of "
                "draws as cars are added) and batched arenas pair every pursuer with every "
                "evader"
            )
        if type(self.actuator_lag) is not bool:
            raise ValueError(f"actuator_lag must be True or False, got {self.actuator_lag!r}")
        for name in (
            "pursuer_speed",
            "pursuer_turn_rate",
            "evader_speed",
            "evader_turn_rate",
            "dt",
            "capture_radius",
            "target_radius",
        ):
            _positive(name, getattr(self, name))
        for name in ("capture_reward", "loss_reward", "step_reward_weight"):
            _finite(name, getattr(self, name))
        if self.step_reward_weight < 0:
            raise ValueError(f"step_reward_weight must be >= 0, got {self.step_reward_weight!r}")
        for name in (
            "start_margin",
            "start_min_distance",
            "position_noise",
            "heading_noise",
            "dt_jitter",
        ):
            _finite(name, getattr(self, name))
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        _finite("packet_loss", self.packet_loss)
        if not 0.0 <= self.packet_loss < 1.0:
            raise ValueError(f"packet_loss must be in [0, 1), got {self.packet_loss!r}")
        _pair("dt_range", self.dt_range, 2)
        lo, hi = self.dt_range
        if self.dt_jitter and not (0 < lo <= self.dt <= hi):  # the jittered steps' bounds
            raise ValueError(
                f"dt_range {self.dt_range} must hold dt ({self.dt}) with 0 < low: with "
                f"dt_jitter > 0 the steps' durations are drawn around dt within it"
            )
        if self.reward_far is not None:
            _positive("reward_far", self.reward_far)
            if self.reward_far <= self.capture_radius:
                raise ValueError(
                    f"reward_far ({self.reward_far}) must exceed capture_radius "
                    f"({self.capture_radius})"
                )
        _pair("arena", self.arena, 4)
        x0, y0, x1, y1 = self.arena
        if x1 <= x0 or y1 <= y0:
            raise ValueError(f"arena must have x_max > x_min and y_max > y_min, got {self.arena}")
        if self.target is not None:
            _pair("target", self.target, 2)
            tx, ty = self.target
            if not (x0 < tx < x1 and y0 < ty < y1):
                raise ValueError(f"target {self.target} lies outside the arena {self.arena}")
        if 2 * self.start_margin >= min(x1 - x0, y1 - y0):
            raise ValueError(f"start_margin {self.start_margin} leaves no room in {self.arena}")
        # pymunk tests contacts at a step's end only: a car that moves more than its radius
        # in a step could pass through another car, a wall or the target unseen
        longest = max(self.dt, self.dt_range[1] if self.dt_jitter else 0.0)
        speed, car = max((self.pursuer_speed, "a pursuer"), (self.evader_speed, "an evader"))
        if speed * longest > self.capture_radius / 2:
            step = f"dt ({self.dt} s)" if longest == self.dt else f"dt_range's top ({longest} s)"
            raise ValueError(
                f"{step} is too long: {car} would move {speed * longest:.3g} px in a step, "
                f"more than half the capture radius ({self.capture_radius} px), and could "
                "pass through another car, a wall or the target"
            )

    # ---- derived quantities -------------------------------------------------------------
    @property
    def pursuer_turn_radius(self) -> float:
        """R_p = V_p / (V_p / R_p), px (100.56 px for the paper)."""
        return self.pursuer_speed / self.pursuer_turn_rate

    @property
    def evader_turn_radius(self) -> float:
        """R_e, px (49.17 px for the paper)."""
        return self.evader_speed / self.evader_turn_rate

    @property
    def realistic(self) -> bool:
        """Whether any of the robot-realism disturbances is on."""
        return bool(
            self.position_noise or self.heading_noise or self.dt_jitter or self.packet_loss
            or self.actuator_lag or self.eps_dot_filter > 1
        )  # fmt: skip

    @property
    def car_radius(self) -> float:
        """Each car is a disc of radius l/2, px."""
        return self.capture_radius / 2

    @property
    def diagonal(self) -> float:
        """Length of the arena's diagonal, px."""
        x0, y0, x1, y1 = self.arena
        return math.hypot(x1 - x0, y1 - y0)

    @property
    def agents(self) -> list[str]:
        """Agent names in PettingZoo order: pursuers first, then evaders."""
        return [f"pursuer_{i}" for i in range(self.n_pursuers)] + [
            f"evader_{i}" for i in range(self.n_evaders)
        ]

    def replace(self, **changes: Any) -> GameConfig:
        """A copy with some fields changed; unknown keys raise ``ValueError``."""
        return GameConfig.from_kwargs(**{**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (JSON-serialisable)."""
        return {f: getattr(self, f) for f in FIELDS}

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> GameConfig:
        """Build a config; an unknown key raises ``ValueError`` listing the valid ones."""
        unknown = sorted(set(kwargs) - set(FIELDS))
        if unknown:
            raise ValueError(f"unknown config keys {unknown}; valid keys: {list(FIELDS)}")
        for key in ("arena", "target", "dt_range"):
            if isinstance(kwargs.get(key), list | np.ndarray):
                kwargs[key] = tuple(kwargs[key])
        return cls(**kwargs)


def is_integer(value: object) -> bool:
    """``value`` is an integer of any type (numpy's too) but not a bool. (A function of an
    ``object``: mypy takes ``int`` and ``numbers.Integral`` for disjoint types.)"""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _finite(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _pair(name: str, value: Any, size: int) -> None:
    """``value`` is a tuple of ``size`` finite numbers (the shapes of arena, target, ranges)."""
    shape = {2: "(x, y)" if name == "target" else "(low, high)", 4: "(x_min, y_min, x_max, y_max)"}
    if not isinstance(value, tuple) or len(value) != size:
        extra = " or None" if name == "target" else ""
        raise ValueError(f"{name} must be {shape[size]}{extra}, got {value!r}")
    for v in value:
        _finite(name, v)


def _positive(name: str, value: Any) -> None:
    _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GameConfig))

PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "classic": {"target": None},
    "experiment": {
        "position_noise": 1.0,
        "heading_noise": 0.05,
        "dt_jitter": 0.02,
        "packet_loss": 0.05,
        "actuator_lag": True,
        "eps_dot_filter": 3,
    },
}
"""Named configurations: ``paper`` (Section 7), ``classic`` (no target, Eq. 25) and
``experiment`` (the paper's robots in simulation: camera noise, jittered steps, lost
packets, actuator lag, the low-pass on eps_dot)."""


def make_config(preset: str = "paper", **overrides: Any) -> GameConfig:
    """The config of a named preset with some fields overridden."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(PRESETS)}")
    return GameConfig.from_kwargs(**{**PRESETS[preset], **overrides})


def parse_overrides(pairs: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """Config overrides from ``KEY=VALUE`` strings (a command line's ``--config``), each value
    a Python literal (``ast.literal_eval``: numbers, tuples, None; no code is run), checked by
    building the config: a malformed pair or an invalid value raises ``ValueError`` naming
    it."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"config override {pair!r} is not KEY=VALUE")
        try:
            out[key] = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            raise ValueError(
                f"config override {pair!r}: {text.strip()!r} is not a literal (a number, a "
                "tuple such as (0, 0, 300, 200), True/False or None)"
            ) from None
    make_config(**out)  # the values checked, named by field
    return out


ENV_KEYWORDS = ("config", "preset", "render_mode", "max_cycles", "start_filter", "finished_agents")
"""The PettingZoo env's own keyword arguments (``twocars.env``); its others are the
config's fields."""


def check_keywords(given: Iterable[str], own: tuple[str, ...] = ENV_KEYWORDS) -> None:
    """A keyword argument that is neither one of ``own`` nor a config field is a
    ``ValueError`` naming both lists."""
    unknown = sorted(set(given) - set(own) - set(FIELDS))
    if unknown:
        raise ValueError(
            f"unknown keyword arguments {unknown}; valid: {list(own)} and the config's "
            f"fields {list(FIELDS)}"
        )
