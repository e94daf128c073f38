"""The game core: a pymunk world of cars, walls and a target. Knows nothing of PettingZoo.

Each car is a kinematic body with a sensor disc of radius l/2 moving by the kinematics of
Eqs 19-20, ``x' = V cos(theta), y' = V sin(theta), theta' = (V/R) delta``. The steering delta
is held for one step of ``dt`` seconds; the car then travels an exact circular arc, which
pymunk integrates exactly because each step the body is given the arc's chord velocity and
the turn rate (``twocars.rules.arc_velocities``). The space steps once per joint action.
pymunk's collision handlers report the step's contacts (``Contacts``), which
``twocars.rules.settle`` turns into events:

- capture: a pursuer's disc touches an evader's disc (distance < l, Eq. 24);
- the target reached: an evader's disc touches the target's disc;
- leaving the arena: a car's centre crosses the arena's rectangle (the walls are segments
  offset outward by the car radius, so the disc touches them exactly then).

Cars are indexed pursuers first, then evaders. A car that is out of the game (captured,
arrived, left) is removed from the space (``remove``) and keeps its last pose.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import pymunk

from twocars.config import GameConfig
from twocars.rules import arc_velocities, car_constants

Pose = tuple[float, float, float]

PURSUER, EVADER, TARGET, WALL = 1, 2, 3, 4  # pymunk collision types
LAG_PERIOD = 0.09  # s: the period at which Tables 1-2 were identified
LAG_POLES = {"pursuer": (0.5380, 0.3624), "evader": (0.5156, 0.2243)}  # (speed, turn rate)
# The hot path calls pymunk's own cffi bindings of Chipmunk directly when they are there: the
# public properties wrap the same calls in Python functions and a Vec2d per read (about
# 1.5x the instructions per step). Without them (another pymunk layout), the properties.
try:
    from pymunk._chipmunk_cffi import lib as _chipmunk
except ImportError:  # pragma: no cover - depends on pymunk's internals
    _chipmunk = None
# not Body.__setattr__, a Python-level hook (mypy reads a property with a setter as an overload)
_set_velocity: Callable[[pymunk.Body, Sequence[float]], None]
_set_velocity = pymunk.Body.velocity.fset  # type: ignore[attr-defined]
_CATEGORY = {PURSUER: 0b0001, EVADER: 0b0010, TARGET: 0b0100, WALL: 0b1000}
_MASK = {PURSUER: 0b1010, EVADER: 0b1101, TARGET: 0b0010, WALL: 0b0011}  # whom each touches


@dataclass
class Contacts:
    """What pymunk's handlers reported in one step (car indices), for ``twocars.rules``."""

    pairs: list[tuple[int, int]] = field(default_factory=list)
    """(evader, pursuer) pairs whose discs began to touch."""
    on_target: list[int] = field(default_factory=list)
    """Evaders whose disc began to touch the target's."""
    outside: list[int] = field(default_factory=list)
    """Cars whose disc touched an (offset) wall: their centre left the arena."""


class Arena:
    """The pymunk world of one game. ``reset`` places the cars, ``step`` moves them."""

    def __init__(self, config: GameConfig) -> None:
        self.config = config
        n_p, n_e = config.n_pursuers, config.n_evaders
        self.n_pursuers = n_p
        self.n_cars = n_p + n_e
        self.speed, self.max_turn = car_constants(config)
        self.v = list(self.speed)  # current forward speed, px/s (below V only with the lag)
        # first-order actuator poles per LAG_PERIOD (Tables 1-2): (speed, turn rate)
        self.poles = [LAG_POLES["pursuer"]] * n_p + [LAG_POLES["evader"]] * n_e
        self.x = [0.0] * self.n_cars
        self.y = [0.0] * self.n_cars
        self.heading = [0.0] * self.n_cars
        self.turn = [0.0] * self.n_cars  # turn rate applied during the last step, rad/s
        self.alive = [False] * self.n_cars
        self.live: list[int] = []
        self.steps = 0
        self.time = 0.0  # game time, s
        self._pending: list[tuple[int, int, int]] = []  # (kind, a, b) from the handlers
        self.space: pymunk.Space | None = None
        self.fast_path = True
        """Call Chipmunk through pymunk's cffi bindings on the hot path (same results)."""

    # ---- world ----------------------------------------------------------------------------
    def _build(self) -> None:
        cfg = self.config
        space = pymunk.Space()
        self._shape_car: dict[pymunk.Shape, int] = {}
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        for i in range(self.n_cars):
            kind = PURSUER if i < self.n_pursuers else EVADER
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = _sensor(pymunk.Circle(body, cfg.car_radius), kind)
            self.bodies.append(body)
            self.shapes.append(shape)
            self._shape_car[shape] = i
        self._handles = [body._body for body in self.bodies]  # Chipmunk's cpBody pointers
        self._space_handle = space._space
        static = space.static_body
        if cfg.target is not None:
            space.add(_sensor(pymunk.Circle(static, cfg.target_radius, cfg.target), TARGET))
        r = cfg.car_radius
        x0, y0, x1, y1 = cfg.arena
        x0, y0, x1, y1 = x0 - r, y0 - r, x1 + r, y1 + r
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            space.add(_sensor(pymunk.Segment(static, a, b, 0.0), WALL))
        space.on_collision(PURSUER, EVADER, begin=self._begin, data=PURSUER)
        space.on_collision(EVADER, TARGET, begin=self._begin, data=TARGET)
        space.on_collision(PURSUER, WALL, begin=self._begin, data=WALL)
        space.on_collision(EVADER, WALL, begin=self._begin, data=WALL)
        self.space = space

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: int) -> None:
        a, b = arbiter.shapes
        self._pending.append((kind, self._shape_car.get(a, -1), self._shape_car.get(b, -1)))

    def reset(self, poses: Sequence[Pose]) -> None:
        """Start a game with car i at ``poses[i]`` = (x, y, heading)."""
        if len(poses) != self.n_cars:
            raise ValueError(f"expected {self.n_cars} poses, got {len(poses)}")
        if self.space is None:
            self._build()
        for i in list(self.live):  # out of the space: a car re-enters with no contacts
            self.remove(i)
        self._pending.clear()
        self.steps = 0
        self.time = 0.0
        self.v = [0.0] * self.n_cars if self.config.actuator_lag else list(self.speed)
        for i, (x, y, th) in enumerate(poses):
            self.x[i], self.y[i], self.heading[i], self.turn[i] = float(x), float(y), float(th), 0.0
            body = self.bodies[i]
            body.position = (self.x[i], self.y[i])
            self.space.add(body, self.shapes[i])  # type: ignore[union-attr]
            self.alive[i] = True
        self.live = list(range(self.n_cars))

    def step(self, steering: Sequence[float], dt: float | None = None) -> Contacts | None:
        """Move every live car for one step (``dt``, default the config's) with steering
        ``steering[i]`` in [-1, 1]. Returns the step's ``Contacts``, or None when nothing
        touched. The cars stay in the game: ``remove`` takes out those the rules put out."""
        dt = self.config.dt if dt is None else dt
        heading, turn, live = self.heading, self.turn, self.live
        max_turn, speed, current = self.max_turn, self.speed, self.v
        lag = self.config.actuator_lag
        fast = self.fast_path and _chipmunk is not None
        handles, bodies = self._handles, self.bodies
        if lag:  # Tables 1-2: y[k+1] = a y[k] + (1 - a) y_steady, a per LAG_PERIOD
            for i in live:
                a_v, a_w = (p ** (dt / LAG_PERIOD) for p in self.poles[i])
                turn[i] = a_w * turn[i] + (1.0 - a_w) * max_turn[i] * steering[i]
                current[i] = a_v * current[i] + (1.0 - a_v) * speed[i]
        else:
            for i in live:
                turn[i] = max_turn[i] * steering[i]  # Eqs 19-20: theta' = (V / R) delta
        velocities = arc_velocities(current, turn, heading, dt, live)  # the arcs' chords
        x, y = self.x, self.y
        # the heading as pymunk would integrate an angle (a + w dt), which it does not need
        if fast:  # Chipmunk's step itself: no body is added or removed while it runs
            set_velocity = _chipmunk.cpBodySetVelocity
            for i, velocity in zip(live, velocities, strict=True):
                set_velocity(handles[i], velocity)
                vx, vy = velocity
                x[i] += vx * dt  # Chipmunk's kinematic integration, p + v dt, mirrored
                y[i] += vy * dt
                heading[i] += turn[i] * dt
            _chipmunk.cpSpaceStep(self._space_handle, dt)
        else:
            for i, velocity in zip(live, velocities, strict=True):
                _set_velocity(bodies[i], velocity)
            self.space.step(dt)  # type: ignore[union-attr]
            for i in live:
                x[i], y[i] = bodies[i].position
                heading[i] += turn[i] * dt
        self.steps += 1
        self.time += dt
        if not self._pending:
            return None
        return self._contacts()

    def _contacts(self) -> Contacts:
        """The handlers' reports as ``Contacts`` (what they mean is ``twocars.rules``')."""
        contacts = Contacts()
        for kind, a, b in sorted(self._pending):
            if kind == PURSUER:
                contacts.pairs.append((b, a))
            elif kind == TARGET:
                contacts.on_target.append(a)
            else:
                contacts.outside.append(a)
        self._pending.clear()
        return contacts

    def remove(self, i: int) -> None:
        """Take car i out of the game (it keeps its last pose)."""
        if self.alive[i]:
            self.alive[i] = False
            self.turn[i] = 0.0
            self.live.remove(i)
            self.space.remove(self.bodies[i], self.shapes[i])  # type: ignore[union-attr]

    def pose(self, i: int) -> Pose:
        return (self.x[i], self.y[i], self.heading[i])

    # ---- pickling: the space holds callbacks, so rebuild it from the state ----------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("space", "bodies", "shapes", "_shape_car", "_handles", "_space_handle"):
            state.pop(key, None)
        state["_pending"] = []
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.space = None
        alive, live, steps, turn = list(self.alive), list(self.live), self.steps, list(self.turn)
        game_time, v = self.time, list(self.v)
        self.live, self.alive = [], [False] * self.n_cars
        self.reset([self.pose(i) for i in range(self.n_cars)])
        for i in range(self.n_cars):
            if not alive[i]:
                self.remove(i)
        self.live, self.steps, self.turn = live, steps, turn
        self.time, self.v = game_time, v


_Shape = TypeVar("_Shape", bound=pymunk.Shape)


def _sensor(shape: _Shape, kind: int) -> _Shape:
    shape.sensor = True
    shape.collision_type = kind
    shape.filter = pymunk.ShapeFilter(categories=_CATEGORY[kind], mask=_MASK[kind])
    return shape
