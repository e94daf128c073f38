"""The classic game's evader (no target): a known strong evasion law that never drives out
of the arena by itself.

The pursuer is faster (19.8 against 11.2 px/s) and the evader more agile (turning radius
49 against 101 px). Far from the pursuer the evader flees along the line of sight; once the
pursuer is within ``trigger`` x its turning radius it swerves, turning at full rate toward
the centre of the pursuer's turning circle on its own side: a point the pursuer cannot
reach without a detour (the homicidal chauffeur's escape, Isaacs 1965). With a capture
distance of a tenth of its turning radius and this speed ratio, the homicidal chauffeur
could not force capture in open space of an evader that turns at will (Isaacs' condition
l/R > sqrt(1 - g^2) + asin(g) - 1 with g = 0.57: 0.10 against 0.43); here the evader
turns on a 49 px circle, and the walls are what the pursuer can use.

The walls: the evader never leaves the arena on its own. A pose has ``room`` when one of
its two full-turn circles fits inside the walls (kept ``margin`` away): turning on it keeps
the car in for ever. It is ``viable`` when it has room, or reaches a pose with room by one
constant steering (of ``STEERINGS``) within ``HORIZON`` steps, staying inside. Each step the
evader takes, of the steerings nearest its wish, the first after which it is still viable;
the plan that made the pose viable remains one after the step, so from a viable start
(``room_to_stay``) it is viable for ever.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twocars import fused
from twocars.config import GameConfig
from twocars.fused.evasion import evade_many
from twocars.observation import SIZE, index, wrap
from twocars.policies import turn_toward
from twocars.starts import Start

_X, _Y, _H, _XR, _YR, _PSI, _D = (
    int(i) for i in index("x", "y", "heading", "x_rel", "y_rel", "psi", "distance")
)
_COLUMNS = np.array([_X, _Y, _H, _XR, _YR, _PSI, _D])
STEERINGS = np.linspace(-1.0, 1.0, 9)
"""The steerings the evader weighs (its wish among them)."""
HORIZON = 60
"""Steps within which a viable pose reaches room by a constant steering (5.4 s)."""


def room(
    x: Any, y: Any, heading: Any, radius: float, inner: tuple[float, float, float, float]
) -> Any:
    """How far inside ``inner`` (x_min, y_min, x_max, y_max: the arena shrunk by the turning
    radius and a margin) the centre of the better of a car's two full-turn circles lies, px
    (< 0: neither fits), for poses given as floats (a float, with ``math``) or arrays."""
    x0, y0, x1, y1 = inner
    if isinstance(heading, float | int):
        s, c = math.sin(heading), math.cos(heading)
        return max(
            min(cx - x0, x1 - cx, cy - y0, y1 - cy)
            for cx, cy in ((x - radius * s, y + radius * c), (x + radius * s, y - radius * c))
        )
    s, c = np.sin(heading), np.cos(heading)
    fit = [
        np.minimum(np.minimum(cx - x0, x1 - cx), np.minimum(cy - y0, y1 - cy))
        for cx, cy in ((x - radius * s, y + radius * c), (x + radius * s, y - radius * c))
    ]
    return np.maximum(*fit)


@dataclass(frozen=True)
class Evade:
    """The wall-aware evasion law (the module's docstring), on an evader's observation."""

    turn_rate: float
    speed: float
    dt: float
    arena: tuple[float, float, float, float]
    pursuer_radius: float
    margin: float
    """Least distance kept between the car's centre and a wall, px (its radius and more)."""
    trigger: float = 0.75
    _arcs: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)
    _numbers: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # each steering of STEERINGS held k = 1 .. HORIZON steps, in the car's own frame
        # (along its heading, to its left): the poses of the exact arcs of Eqs 19-20 (which
        # twocars.rules.arc_velocity lands on) and their two full-turn circles' centres,
        # rotated to a heading by two products each
        w = STEERINGS[:, None] * self.turn_rate
        t = np.arange(1, HORIZON + 1)[None, :] * self.dt
        turn = w * t
        safe = np.where(w == 0.0, 1.0, w)
        along = np.where(w == 0.0, self.speed * t, self.speed * np.sin(turn) / safe)
        left = np.where(w == 0.0, 0.0, self.speed * (1.0 - np.cos(turn)) / safe)
        r = self.radius
        table = [along, left]
        for side in (1.0, -1.0):  # a circle's centre: r to the side of the pose's heading
            table += [along - side * r * np.sin(turn), left + side * r * np.cos(turn)]
        along_left = (np.ascontiguousarray(table[0::2]), np.ascontiguousarray(table[1::2]))
        object.__setattr__(self, "_arcs", (*along_left, turn))
        k = [self.turn_rate, self.speed, self.dt, self.pursuer_radius, self.trigger, self.margin]
        numbers = (np.array(k), np.array(self.inner), np.array(self.arena, dtype=np.float64))
        object.__setattr__(self, "_numbers", numbers)  # the compiled law's

    @property
    def radius(self) -> float:
        return self.speed / self.turn_rate

    @property
    def inner(self) -> tuple[float, float, float, float]:
        """Where a full-turn circle's centre may lie: the arena shrunk by radius and margin."""
        gap = self.radius + self.margin
        x0, y0, x1, y1 = self.arena
        return x0 + gap, y0 + gap, x1 - gap, y1 - gap

    def __call__(self, obs: np.ndarray) -> float:
        if fused.ENABLED:  # the same numbers, compiled (tested): 120 us a call in Python
            return float(self.batch(np.asarray(obs).reshape(1, -1))[0])
        return self.steer(obs)

    def steer(self, obs: np.ndarray) -> float:
        """The law in Python (what ``twocars.fused.evasion`` compiles)."""
        x, y, th = float(obs[_X]), float(obs[_Y]), float(obs[_H])
        c, s = math.cos(th), math.sin(th)
        xr, yr = float(obs[_XR]), float(obs[_YR])
        px, py = x + c * yr - s * xr, y + s * yr + c * xr  # x' is to the left of the heading
        if float(obs[_D]) < self.trigger * self.pursuer_radius:  # swerve into its circle
            pth = th + float(obs[_PSI])
            lx, ly = -math.sin(pth), math.cos(pth)  # the pursuer's left
            side = 1.0 if (x - px) * lx + (y - py) * ly >= 0 else -1.0
            aim = (px + side * self.pursuer_radius * lx, py + side * self.pursuer_radius * ly)
        else:  # flee along the line of sight
            aim = (2 * x - px, 2 * y - py)
        wish = turn_toward(wrap(th - math.atan2(aim[1] - y, aim[0] - x)), self.turn_rate, self.dt)
        return self.inside(x, y, th, wish)

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """``__call__`` of each row of ``obs`` (k, SIZE): the same numbers, compiled where
        numba is installed (``twocars.fused.evasion``; tested row by row)."""
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] <= _COLUMNS.max():
            raise ValueError(f"observations must be rows of {SIZE} entries, got shape {obs.shape}")
        if not fused.ENABLED:
            return np.array([self.steer(row) for row in obs], dtype=np.float64)
        along, left, _ = self._arcs
        k, inner, arena = self._numbers
        out = np.empty(len(obs))
        evade_many(
            np.ascontiguousarray(obs), _COLUMNS, k, inner, arena, along, left, STEERINGS, out
        )
        return out

    def poses(self, x: Any, y: Any, heading: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The poses reached from poses (x, y, heading) (floats, or arrays of shape (m,)) by
        each steering of ``STEERINGS`` held k = 1 .. ``HORIZON`` steps: (m, 9, HORIZON)."""
        xs, ys = self._world(x, y, heading)
        h = np.asarray(heading, dtype=np.float64).reshape(-1, 1, 1)
        return xs[0], ys[0], h + self._arcs[2]

    def _world(self, x: Any, y: Any, heading: Any) -> tuple[np.ndarray, np.ndarray]:
        """The frame table of ``__post_init__`` placed at the poses: x and y of (arc pose,
        left circle's centre, right circle's centre) x (m, 9, HORIZON)."""
        along, left, _ = self._arcs
        if isinstance(heading, float | int):  # one pose: products with floats
            c, s = math.cos(heading), math.sin(heading)
            return (x + c * along - s * left)[:, None], (y + s * along + c * left)[:, None]
        px, py, h = (np.asarray(v, dtype=np.float64).reshape(1, -1, 1, 1) for v in (x, y, heading))
        hc, hs = np.cos(h), np.sin(h)
        along, left = along[:, None], left[:, None]
        return px + hc * along - hs * left, py + hs * along + hc * left

    def viable_many(self, x: Any, y: Any, heading: Any) -> np.ndarray:
        """``viable`` of each of m poses (arrays of shape (m,)) at once."""
        now = np.asarray(room(x, y, heading, self.radius, self.inner) >= 0.0).reshape(-1)
        xs, ys = self._world(x, y, heading)
        return now | self._reaches_room(xs, ys).reshape(-1)

    def _reaches_room(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """From ``_world``'s table: whether some held steering reaches a pose whose circle
        fits before any pose on the way is outside the walls (with the margin)."""
        x0, y0, x1, y1 = self.arena
        m = self.margin
        i0, j0, i1, j1 = self.inner
        out = (np.abs(xs[0] - (x0 + x1) / 2) > (x1 - x0) / 2 - m) | (
            np.abs(ys[0] - (y0 + y1) / 2) > (y1 - y0) / 2 - m
        )
        fits = (np.abs(xs[1:] - (i0 + i1) / 2) <= (i1 - i0) / 2) & (
            np.abs(ys[1:] - (j0 + j1) / 2) <= (j1 - j0) / 2
        )
        ahead = ~np.logical_or.accumulate(out, axis=-1)  # not outside yet, up to step k
        return np.asarray((fits.any(0) & ahead).any(axis=(-2, -1)))

    def viable(self, x: float, y: float, heading: float) -> bool:
        """Whether the pose has room, or reaches room by one held steering of ``STEERINGS``
        within ``HORIZON`` steps, every pose on the way inside the walls (with the margin)."""
        if room(x, y, heading, self.radius, self.inner) >= 0.0:
            return True
        return bool(self._reaches_room(*self._world(x, y, heading)).any())

    def inside(self, x: float, y: float, heading: float, wish: float) -> float:
        """The steering nearest ``wish`` after which the car is still ``viable`` (from a
        pose that is not, the one leaving it the most room)."""
        if self.viable(*self.step(x, y, heading, wish)):
            return wish
        order = np.argsort(np.abs(STEERINGS - wish), kind="stable")
        nearest = [float(STEERINGS[k]) for k in order]
        for u in nearest:  # one at a time: the nearest are the likeliest
            if self.viable(*self.step(x, y, heading, u)):
                return u
        return max(
            nearest, key=lambda u: room(*self.step(x, y, heading, u), self.radius, self.inner)
        )

    def step(
        self, x: float, y: float, heading: float, steering: float
    ) -> tuple[float, float, float]:
        """The pose one step on, ``steering`` held (the arcs of ``poses``)."""
        w = steering * self.turn_rate
        h = heading + w * self.dt
        if w == 0.0:
            d = self.speed * self.dt
            return x + d * math.cos(heading), y + d * math.sin(heading), h
        r = self.speed / w
        return (
            x + r * (math.sin(h) - math.sin(heading)),
            y - r * (math.cos(h) - math.cos(heading)),
            h,
        )


def evade(config: GameConfig, trigger: float = 0.75) -> Evade:
    """The wall-aware evader of the classic game (``Evade``)."""
    return Evade(
        config.evader_turn_rate, config.evader_speed, config.dt, config.arena,
        config.pursuer_turn_radius, config.car_radius + 0.5, trigger,
    )  # fmt: skip


@functools.lru_cache(maxsize=16)
def _law(config: GameConfig) -> Evade:
    return evade(config)  # its arc table is built once per game, not once per start


def room_to_stay(config: GameConfig, start: Start) -> bool:
    """A start filter: every evader starts ``viable``, so that ``Evade`` never leaves the
    arena (a start heading into a wall too close to turn away is no game)."""
    law = _law(config)
    return all(law.viable(*start[f"evader_{j}"]) for j in range(config.n_evaders))
