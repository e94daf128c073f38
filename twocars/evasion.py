"""The classic game's evader (no target): a known strong evasion law that never drives out
of the arena by itself.

The pursuer is faster (19.8 against 11.2 px/s) and the evader more agile (turning radius
49 against 101 px). Far from the pursuer the evader flees along the line of sight; once the
pursuer is within ``trigger`` x its turning radius it swerves, turning at full rate toward
the centre of the pursuer's turning circle on its own side: a point the pursuer cannot
reach without a detour (the homicidal chauffeur's escape, Isaacs 1965). With its capture
distance of a tenth of its turning radius and this speed ratio, the homicidal chauffeur
cannot force capture in open space (Isaacs' condition l/R > sqrt(1 - g^2) + asin(g) - 1
with g = 0.57: 0.10 against 0.43); here the walls are what the pursuer can use.

The walls: the evader never leaves the arena on its own. A pose has ``room`` when one of
its two full-turn circles fits inside the walls (kept ``margin`` away): turning on it keeps
the car in for ever. It is ``viable`` when it has room, or reaches a pose with room by one
constant steering (of ``STEERINGS``) within ``HORIZON`` steps, staying inside. Each step the
evader takes, of the steerings nearest its wish, the first after which it is still viable;
the plan that made the pose viable remains one after the step, so from a viable start
(``room_to_stay``) it is viable for ever.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twocars.config import GameConfig
from twocars.observation import index, wrap
from twocars.policies import turn_toward

_X, _Y, _H, _XR, _YR, _PSI, _D = (
    int(i) for i in index("x", "y", "heading", "x_rel", "y_rel", "psi", "distance")
)
STEERINGS = np.linspace(-1.0, 1.0, 9)
"""The steerings the evader weighs (its wish among them)."""
HORIZON = 60
"""Steps within which a viable pose reaches room by a constant steering (5.4 s)."""


def room(
    x: np.ndarray | float,
    y: np.ndarray | float,
    heading: np.ndarray | float,
    radius: float,
    inner: tuple[float, float, float, float],
) -> np.ndarray:
    """How far inside ``inner`` (x_min, y_min, x_max, y_max: the arena shrunk by the turning
    radius and a margin) the centre of the better of a car's two full-turn circles lies, px
    (< 0: neither fits), for poses given as floats or arrays."""
    x0, y0, x1, y1 = inner
    s, c = np.sin(heading), np.cos(heading)
    best = None
    for side in (1.0, -1.0):
        cx, cy = x - side * radius * s, y + side * radius * c
        fit = np.minimum(np.minimum(cx - x0, x1 - cx), np.minimum(cy - y0, y1 - cy))
        best = fit if best is None else np.maximum(best, fit)
    return np.asarray(best)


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

    def arcs(self, x: float, y: float, heading: float, steps: int) -> tuple[np.ndarray, ...]:
        """Poses after k = 1 .. ``steps`` steps of each steering of ``STEERINGS`` held (rows):
        the exact arcs of Eqs 19-20 (``twocars.rules.arc_velocity`` lands on them)."""
        w = STEERINGS[:, None] * self.turn_rate
        t = np.arange(1, steps + 1)[None, :] * self.dt
        h = heading + w * t
        safe = np.where(w == 0.0, 1.0, w)
        turning = w != 0.0
        xs = np.where(turning, x + self.speed * (np.sin(h) - math.sin(heading)) / safe,
                      x + self.speed * t * math.cos(heading))  # fmt: skip
        ys = np.where(turning, y - self.speed * (np.cos(h) - math.cos(heading)) / safe,
                      y + self.speed * t * math.sin(heading))  # fmt: skip
        return xs, ys, h

    def viable(self, x: float, y: float, heading: float) -> bool:
        """Whether the pose has room, or reaches room by one held steering of ``STEERINGS``
        within ``HORIZON`` steps, every pose on the way inside the walls (with the margin)."""
        if room(x, y, heading, self.radius, self.inner) >= 0.0:
            return True
        xs, ys, hs = self.arcs(x, y, heading, HORIZON)
        x0, y0, x1, y1 = self.arena
        m = self.margin
        out = (xs < x0 + m) | (xs > x1 - m) | (ys < y0 + m) | (ys > y1 - m)
        fits = room(xs, ys, hs, self.radius, self.inner) >= 0.0
        first_out = np.where(out.any(1), out.argmax(1), HORIZON)
        first_fit = np.where(fits.any(1), fits.argmax(1), HORIZON)
        return bool((first_fit < first_out).any())

    def inside(self, x: float, y: float, heading: float, wish: float) -> float:
        """The steering nearest ``wish`` after which the car is still ``viable`` (from a
        pose that is not, the one leaving it the most room)."""
        if self.viable(*self.step(x, y, heading, wish)):
            return wish
        xs, ys, hs = self.arcs(x, y, heading, 1)
        for k in np.argsort(np.abs(STEERINGS - wish), kind="stable"):
            if self.viable(float(xs[k, 0]), float(ys[k, 0]), float(hs[k, 0])):
                return float(STEERINGS[k])
        fit = room(xs[:, 0], ys[:, 0], hs[:, 0], self.radius, self.inner)
        return float(STEERINGS[int(np.argmax(fit))])

    def step(
        self, x: float, y: float, heading: float, steering: float
    ) -> tuple[float, float, float]:
        """The pose one step on, ``steering`` held (the arc of ``arcs``)."""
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


def room_to_stay(config: GameConfig, start: dict[str, tuple[float, float, float]]) -> bool:
    """A start filter: every evader starts ``viable``, so that ``Evade`` never leaves the
    arena (a start heading into a wall too close to turn away is no game)."""
    law = evade(config)
    return all(law.viable(*start[f"evader_{j}"]) for j in range(config.n_evaders))
