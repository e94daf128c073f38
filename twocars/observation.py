"""What an agent sees: the observation layout, its bounds, and the kernel that computes it.

Every agent observes itself relative to one opponent (a pursuer: the evader it chases; an
evader: its nearest pursuer) and to the target. Pick entries by name, never by index::

    idx = twocars.observation.index("eps", "eps_dot")   # the paper's controller inputs
    x = obs[idx]

The kernel ``relative`` is written once for Python floats and numpy arrays: pass
``observation.SCALAR`` (the default) or ``observation.ARRAY`` as ``xp``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from twocars.config import GameConfig

TAU = 2.0 * math.pi


class Field(NamedTuple):
    """One entry of the observation: its name, unit, meaning and bounds in a game."""

    name: str
    unit: str
    meaning: str
    bounds: Callable[[GameConfig], tuple[float, float]]


def _angle(_: GameConfig) -> tuple[float, float]:
    return -math.pi, math.pi


def _rate(c: GameConfig) -> tuple[float, float]:
    return -rate_bound(c), rate_bound(c)


def _length(c: GameConfig) -> tuple[float, float]:  # the diagonal, plus l for the kernel's end
    return -(c.diagonal + c.capture_radius), c.diagonal + c.capture_radius


def _distance(c: GameConfig) -> tuple[float, float]:
    return 0.0, c.diagonal + c.capture_radius


def _closing(c: GameConfig) -> tuple[float, float]:
    return -(c.pursuer_speed + c.evader_speed), c.pursuer_speed + c.evader_speed


def _x(c: GameConfig) -> tuple[float, float]:
    return c.arena[0] - c.capture_radius, c.arena[2] + c.capture_radius


def _y(c: GameConfig) -> tuple[float, float]:
    return c.arena[1] - c.capture_radius, c.arena[3] + c.capture_radius


TABLE: tuple[Field, ...] = (
    Field("eps", "rad", "own heading minus the bearing of the opponent (> 0: opponent to the right); the paper's epsilon", _angle),
    Field("eps_dot", "rad/s", "rate of eps, from the current velocities and turn rates (clipped)", _rate),
    Field("x_rel", "px", "opponent's x' in the own frame of Eqs 21-23 (to the left of the heading)", _length),
    Field("y_rel", "px", "opponent's y' in the own frame (along the heading)", _length),
    Field("psi", "rad", "opponent's heading minus own (psi of Eq. 23 for a pursuer)", _angle),
    Field("distance", "px", "distance D to the opponent (Eq. 42)", _distance),
    Field("distance_rate", "px/s", "rate of D (Eq. 44), from the current velocities", _closing),
    Field("target_angle", "rad", "own heading minus the bearing of the target (0 without target)", _angle),
    Field("target_distance", "px", "own distance to the target (0 without target)", _distance),
    Field("opponent_target_distance", "px", "opponent's distance to the target (0 without target)", _distance),
    Field("x", "px", "own x", _x),
    Field("y", "px", "own y", _y),
    Field("heading", "rad", "own heading, counter-clockwise from the x-axis", _angle),
    Field("los_rate", "rad/s", "rate of the opponent's bearing (line of sight, world frame, clipped)", _rate),
)  # fmt: skip
"""The observation, in index order: the one place its layout is written. ``bounds``, the env
docstring's table and the README's (``markdown_table``; a test checks it) come from it; a
new entry is one row here plus its line in ``relative`` (and in ``relative_pair``, which a
test holds to it)."""
NAMES: tuple[str, ...] = tuple(f.name for f in TABLE)
SIZE = len(NAMES)
_INDEX = {name: i for i, name in enumerate(NAMES)}

PAPER_INPUTS = ("eps", "eps_dot")
"""The inputs of the paper's fuzzy controller (Section 7)."""


PACK = struct.Struct(f"{SIZE}f").pack
"""The kernel's floats as the bytes of a float32 observation (``as_vector``)."""


def as_vector(values: tuple[float, ...]) -> np.ndarray:
    """The kernel's floats as a writable float32 observation (float32 rounding as numpy's):
    packed into a bytearray, 40% cheaper than ``np.array(values, np.float32)`` (measured;
    the single env's hot path inlines it)."""
    return np.frombuffer(bytearray(PACK(*values)), np.float32)


def index(*names: str) -> np.ndarray:
    """Indices of observation entries by name; an unknown name raises ``ValueError``."""
    try:
        return np.array([_INDEX[n] for n in names], dtype=np.intp)
    except KeyError as err:
        raise ValueError(f"unknown observation entry {err.args[0]!r}; valid: {NAMES}") from None


def bounds(config: GameConfig) -> tuple[np.ndarray, np.ndarray]:
    """Finite, physical (low, high) float32 bounds of the observation vector (``TABLE``)."""
    low, high = zip(*(f.bounds(config) for f in TABLE), strict=True)
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def markdown_table(config: GameConfig | None = None) -> str:
    """``TABLE`` as a markdown table, with the bounds in ``config`` (default: the paper's)."""
    config = config if config is not None else GameConfig()

    def number(v: float) -> str:
        if abs(abs(v) - math.pi) < 1e-12:
            return "-pi" if v < 0 else "pi"
        return f"{v:.3g}"

    lines = ["| index | name | unit | bounds | meaning |", "|---|---|---|---|---|"]
    for k, f in enumerate(TABLE):
        lo, hi = f.bounds(config)
        lines.append(f"| {k} | {f.name} | {f.unit} | [{number(lo)}, {number(hi)}] | {f.meaning} |")
    return "\n".join(lines)


class Normalizer:
    """The affine map of observation bounds (low, high) onto [-1, 1]: ``(obs - centre) /
    half_width`` per entry, in float32 (the bounds' own precision). One place for this
    arithmetic: the Gymnasium views and vector envs with ``normalize=True``, and
    ``twocars.sb3.BatchedVecEnv(scale=True)`` use it."""

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        low, high = np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)
        self.centre = (high + low) / 2
        self.half_width = (high - low) / 2

    @classmethod
    def around(cls, centre: np.ndarray, half_width: np.ndarray) -> Normalizer:
        """The map of entries centred on ``centre`` with half-widths ``half_width`` (> 0)."""
        out = cls.__new__(cls)
        out.centre = np.asarray(centre, dtype=np.float32)
        out.half_width = np.asarray(half_width, dtype=np.float32)
        return out

    @classmethod
    def of(cls, config: GameConfig) -> Normalizer:
        """The map of ``bounds(config)``."""
        return cls(*bounds(config))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Observations (any leading shape) mapped to [-1, 1], float32."""
        return ((obs - self.centre) / self.half_width).astype(np.float32)


def rate_bound(config: GameConfig) -> float:
    """|eps_dot| bound: own turn rate plus the line of sight's rate at distance l/2."""
    vmax = config.pursuer_speed + config.evader_speed
    wmax = max(config.pursuer_turn_rate, config.evader_turn_rate)
    return wmax + vmax / config.car_radius


def wrap(angle: Any) -> Any:
    """Angle(s) wrapped into [-pi, pi)."""
    return (angle + math.pi) % TAU - math.pi


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v  # 5x cheaper than min(max(...)) on floats


def _maximum(a: float, b: float) -> float:
    return a if a > b else b


def wrap_array(angle: np.ndarray) -> np.ndarray:
    """``wrap`` for arrays: 10x cheaper than numpy's floor modulo. Not bit for bit ``wrap``:
    an angle already in [-pi, pi) comes back as it is, where ``wrap``'s (a + pi) - pi may move
    it by an ulp (up to 4.4e-16; a third of uniform angles, measured). Both round to the same
    float32, the observation's type (none of 100,000 uniform angles differed), which is what
    keeps single and batched games' observations equal. An angle of exactly +-pi comes out
    as -pi, as from ``wrap``."""
    return angle - TAU * np.floor(angle * (1.0 / TAU) + 0.5)


def _norm(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    return np.sqrt(dx * dx + dy * dy)  # 3x cheaper than np.hypot; no overflow at these sizes


class Ops(NamedTuple):
    """The operations ``relative`` computes with: on Python floats or on numpy arrays."""

    atan2: Callable[[Any, Any], Any]
    hypot: Callable[[Any, Any], Any]
    cos: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    maximum: Callable[[Any, Any], Any]
    clip: Callable[[Any, Any, Any], Any]
    wrap: Callable[[Any], Any]


SCALAR = Ops(math.atan2, math.hypot, math.cos, math.sin, _maximum, _clip, wrap)
"""The kernel's operations on Python floats (``math``)."""
ARRAY = Ops(np.arctan2, _norm, np.cos, np.sin, np.maximum, np.clip, wrap_array)
"""The kernel's operations on numpy arrays."""


def relative(
    sx: Any,
    sy: Any,
    sth: Any,
    sv: Any,
    sw: Any,
    ox: Any,
    oy: Any,
    oth: Any,
    ov: Any,
    target: tuple[float, float] | None,
    rate_max: float,
    min_distance: float,
    xp: Ops = SCALAR,
    trig: tuple[Any, Any, Any, Any] | None = None,
    opponents: Callable[[Any], Any] | None = None,
) -> tuple[Any, ...]:
    """The observation of a car (s) relative to an opponent (o) and the target.

    ``s*``/``o*``: position x, y (px), heading th (rad), speed v (px/s); ``sw``: own current
    turn rate (rad/s). Floats with ``xp=SCALAR``, or arrays with ``xp=ARRAY``. ``trig``:
    (cos sth, sin sth, cos oth, sin oth) when the caller has them. ``opponents``: for arrays
    of every car, the map from a car's entry to its opponent's (then the opponent's target
    distance is taken from the cars' own, the same numbers). Returns the entries of
    ``NAMES`` in order.
    """
    # the operations as locals: 13% cheaper per call than attribute reads (measured)
    atan2, hypot, cos, sin, maximum, clip, wrap = xp
    dx = ox - sx
    dy = oy - sy
    if trig is None:
        c, s, oc, os_ = cos(sth), sin(sth), cos(oth), sin(oth)
    else:
        c, s, oc, os_ = trig
    x_rel = c * dy - s * dx  # Eqs 21-23's frame: y' along the heading, x' to its left
    y_rel = c * dx + s * dy
    d = hypot(dx, dy)  # Eq. 42
    d_safe = maximum(d, min_distance)
    dvx = ov * oc - sv * c
    dvy = ov * os_ - sv * s
    d_rate = (dx * dvx + dy * dvy) / d_safe  # Eq. 44 in continuous time
    los_rate = (dx * dvy - dy * dvx) / (d_safe * d_safe)
    # own heading minus the opponent's bearing, as the bearing's angle in the own frame:
    # sin, cos of (sth - atan2(dy, dx)) are -x_rel / d, y_rel / d (in [-pi, pi], no wrap)
    eps = atan2(-x_rel, y_rel)
    los_rate = clip(los_rate, -rate_max, rate_max)
    eps_dot = clip(sw - los_rate, -rate_max, rate_max)
    psi = wrap(oth - sth)
    if target is None:
        zero = 0.0 * d
        t_angle, t_dist, o_t_dist = zero, zero, zero
    else:
        tx, ty = target
        tdx, tdy = tx - sx, ty - sy
        t_angle = wrap(sth - atan2(tdy, tdx))
        t_dist = hypot(tdx, tdy)
        o_t_dist = hypot(tx - ox, ty - oy) if opponents is None else opponents(t_dist)
    heading = wrap(sth)
    return (
        eps, eps_dot, x_rel, y_rel, psi, d, d_rate, t_angle, t_dist, o_t_dist, sx, sy, heading,
        los_rate,
    )  # fmt: skip


def relative_pair(
    sx: float,
    sy: float,
    sth: float,
    sv: float,
    sw: float,
    ox: float,
    oy: float,
    oth: float,
    ov: float,
    ow: float,
    target: tuple[float, float] | None,
    rate_max: float,
    min_distance: float,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``relative`` of two cars that observe each other (a 1v1 game), on floats, in one call:
    ``(relative(s, o), relative(o, s))``, bit for bit (tested). The pair shares its
    distance, closing speed, line of sight and trigonometry: 31% fewer instructions than two
    calls (callgrind), 8% of a 1v1 env step (the single env's hot path)."""
    atan2, hypot, cos, sin = math.atan2, math.hypot, math.cos, math.sin
    dx, dy = ox - sx, oy - sy
    c, s, oc, os_ = cos(sth), sin(sth), cos(oth), sin(oth)
    d = hypot(dx, dy)  # Eq. 42
    d_safe = d if d > min_distance else min_distance
    dvx, dvy = ov * oc - sv * c, ov * os_ - sv * s
    d_rate = (dx * dvx + dy * dvy) / d_safe  # Eq. 44, the same seen from either car
    los_rate = _clip((dx * dvy - dy * dvx) / (d_safe * d_safe), -rate_max, rate_max)
    x_rel, y_rel = c * dy - s * dx, c * dx + s * dy
    ox_rel, oy_rel = oc * -dy - os_ * -dx, oc * -dx + os_ * -dy
    if target is None:
        zero = 0.0 * d
        t_angle = o_t_angle = t_dist = o_t_dist = zero
    else:
        tx, ty = target
        t_angle, t_dist = wrap(sth - atan2(ty - sy, tx - sx)), hypot(tx - sx, ty - sy)
        o_t_angle, o_t_dist = wrap(oth - atan2(ty - oy, tx - ox)), hypot(tx - ox, ty - oy)
    return (
        atan2(-x_rel, y_rel), _clip(sw - los_rate, -rate_max, rate_max), x_rel, y_rel,
        wrap(oth - sth), d, d_rate, t_angle, t_dist, o_t_dist, sx, sy, wrap(sth), los_rate,
    ), (
        atan2(-ox_rel, oy_rel), _clip(ow - los_rate, -rate_max, rate_max), ox_rel, oy_rel,
        wrap(sth - oth), d, d_rate, o_t_angle, o_t_dist, t_dist, ox, oy, wrap(oth), los_rate,
    )  # fmt: skip
