"""The time-optimal interception of an evader whose path is known (PAPER_NOTES section 1,
condition 3): the 1v1 reference. (``baselines.team`` is the N-player one, and
``baselines.optimal_pursuer`` the ``optimal`` agent that plays both.)

The paper's evader heads for the target disregarding the pursuer, so its path is known from
its start: ``evader_path`` simulates it with the game's own kinematics and law. The pursuer
is a Dubins car; a time-optimal interception runs along a shortest path to the interception
point, of type CS or CC (a full turn, then straight or the opposite full turn). ``intercept``
searches those paths exactly in the game's discrete time: for every turn direction and
every switching step it rolls the pursuer out with the env's own arc kinematics, and finds
the first step at which its disc touches the evader's (the env's capture rule). Paths that
leave the arena before the capture are discarded, so walls are respected. The answer is
optimal among paths whose switches fall on the 0.09 s steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twocars import fused
from twocars.config import GameConfig
from twocars.fused import seek_path
from twocars.observation import SIZE, index
from twocars.policies import seek_target
from twocars.rules import arc_velocity
from twocars.starts import Start

_X, _Y, _H = (int(i) for i in index("x", "y", "heading"))
CS, CC = 1, 2  # a full turn then straight; a full turn then the opposite full turn


def evader_path(config: GameConfig, pose: tuple[float, float, float], steps: int | None = None):
    """Positions (x[k], y[k]) at t = k dt of the paper's evader from ``pose`` (k = 0 ..), up
    to the step it reaches the target (``reached`` True) or ``steps`` (default max_cycles).
    With numba, its turn is compiled (``twocars.fused.seek_path``: the same numbers)."""
    steps = config.max_cycles if steps is None else steps
    if fused.ENABLED:
        return _compiled_path(config, pose, steps)
    return _python_path(config, pose, steps)


def _python_path(config: GameConfig, pose: tuple[float, float, float], steps: int):
    """``evader_path`` in Python: the law and the env's kinematics, step by step."""
    law = seek_target(config)
    obs = np.zeros(SIZE)
    x, y, th = pose
    dt, w_max, v = config.dt, config.evader_turn_rate, config.evader_speed
    tx, ty = config.target  # type: ignore[misc]
    reach = config.car_radius + config.target_radius
    xs, ys = [x], [y]
    while len(xs) <= steps:
        if math.hypot(tx - x, ty - y) < reach:
            return np.array(xs), np.array(ys), True
        obs[_X], obs[_Y], obs[_H] = x, y, th
        w = w_max * law(obs)
        if w == 0.0:  # on the straight to the target: the rest in closed form
            return _straight(config, np.array(xs), np.array(ys), th, steps)
        vx, vy = arc_velocity(v, w, th, dt)  # the env's kinematics, integrated as pymunk does
        x, y, th = x + vx * dt, y + vy * dt, th + w * dt
        xs.append(x)
        ys.append(y)
    return np.array(xs), np.array(ys), math.hypot(tx - x, ty - y) < reach


def _straight(config: GameConfig, xs: np.ndarray, ys: np.ndarray, th: float, steps: int):
    """The path from its last position ``xs[-1], ys[-1]`` on, heading ``th`` straight on,
    up to the target or index ``steps``."""
    x, y, v, dt = float(xs[-1]), float(ys[-1]), config.evader_speed, config.dt
    tx, ty = config.target  # type: ignore[misc]
    reach = config.car_radius + config.target_radius
    k = np.arange(1, steps - len(xs) + 2)  # up to index steps
    sx, sy = x + v * dt * k * math.cos(th), y + v * dt * k * math.sin(th)
    inside = np.flatnonzero(np.hypot(tx - sx, ty - sy) < reach)
    end = int(inside[0]) + 1 if len(inside) else len(k)
    return np.r_[xs, sx[:end]], np.r_[ys, sy[:end]], bool(len(inside))


def _compiled_path(config: GameConfig, pose: tuple[float, float, float], steps: int):
    """``_python_path`` with its turn compiled (``twocars.fused.seek_path.turn``); what the
    kernel cannot be sure of (a partial step of the turn, a pose a hair from the target) is
    decided here, as ``_python_path`` does."""
    law, obs = seek_target(config), np.zeros(SIZE)
    v, w_max, dt = config.evader_speed, config.evader_turn_rate, config.dt  # seek_target's
    tx, ty = config.target  # type: ignore[misc]
    reach, rect = config.car_radius + config.target_radius, np.array(config.arena, np.float64)
    state = np.array(pose, dtype=np.float64)
    xs, ys = np.empty(steps + 1), np.empty(steps + 1)
    xs[0], ys[0] = state[0], state[1]
    n, tested = 0, False
    while True:
        n, how = seek_path.turn(
            state, n, steps, v, w_max, dt, v / w_max, tx, ty, rect, w_max * dt, reach, xs, ys,
            tested,
        )  # fmt: skip
        x, y, th = (float(c) for c in state)
        if how == seek_path.UNSURE:
            if math.hypot(tx - x, ty - y) < reach:
                return xs[: n + 1], ys[: n + 1], True
            tested = True
            continue
        tested = False
        if how == seek_path.UNSETTLED:  # this pose steered as _python_path does
            obs[_X], obs[_Y], obs[_H] = x, y, th
            w = w_max * law(obs)
            if w != 0.0:
                vx, vy = arc_velocity(v, w, th, dt)
                state[:] = x + vx * dt, y + vy * dt, th + w * dt
                n += 1
                xs[n], ys[n] = state[0], state[1]
                continue
            how = seek_path.STRAIGHT
        xs, ys = xs[: n + 1], ys[: n + 1]
        if how == seek_path.STRAIGHT:
            return _straight(config, xs, ys, th, steps)
        if how == seek_path.REACHED:
            return xs, ys, True
        return xs, ys, math.hypot(tx - x, ty - y) < reach


@dataclass(frozen=True)
class Interception:
    """The earliest capture: ``steps`` from now (``time`` = steps dt, inf if none), the
    interception ``point`` (the evader's position then), and the pursuer's controls: turn
    ``sigma`` (+1 left, -1 right) for ``turn_steps`` steps, then straight (CS) or the
    opposite turn (CC)."""

    capturable: bool
    steps: int
    time: float
    point: tuple[float, float]
    sigma: float
    turn_steps: int
    kind: int

    def steering(self, step: int) -> float:
        """The pursuer's steering at ``step`` (0 = now) of this plan."""
        if step < self.turn_steps:
            return self.sigma
        return 0.0 if self.kind == CS else -self.sigma


def pose_after(
    config: GameConfig, pose: tuple[float, float, float], plan: Interception, k: int
) -> tuple[float, float, float]:
    """The pursuer's pose after k steps of ``plan`` from ``pose`` (``rollouts``' arcs)."""
    xs, ys = rollouts(config, pose, np.array([k]), plan.turn_steps + 1)
    side = 0 if plan.sigma > 0 else 1
    x, y = (
        float(xs[plan.kind - 1, side, plan.turn_steps, 0]),
        float(ys[plan.kind - 1, side, plan.turn_steps, 0]),
    )
    w, dt = config.pursuer_turn_rate, config.dt
    turned = min(k, plan.turn_steps)
    heading = pose[2] + plan.sigma * w * dt * turned
    if plan.kind == CC:
        heading -= plan.sigma * w * dt * (k - turned)
    return x, y, heading


def rollouts(
    config: GameConfig, pose: tuple[float, float, float], k: np.ndarray, n_switch: int
) -> tuple[np.ndarray, np.ndarray]:
    """Positions after k steps (an array of steps) of every CS and CC control that switches
    after n = 0 .. n_switch - 1 steps: arrays of shape (kind, sigma, n, len(k)). The steps of
    ``twocars.rules.arc_velocity`` in closed form (their arcs are exact: circles of radius R
    and straights), for every switch at once."""
    x, y, th = pose
    r, w, dt = config.pursuer_turn_radius, config.pursuer_turn_rate, config.dt
    v = config.pursuer_speed
    n = np.arange(n_switch)[:, None]
    k = k[None, :]
    xs = np.empty((2, 2, n_switch, k.shape[1]))
    ys = np.empty_like(xs)
    turned = np.minimum(k, n)  # steps spent in the first turn
    after = (k - turned) * dt  # time since the switch
    steps = np.arange(int(turned.max(initial=0)) + 1)  # the values turned takes
    still = (k - turned) == 0  # the CC path not yet switched: the first turn's heading
    for a, sigma in enumerate((1.0, -1.0)):
        cx, cy = x - sigma * r * math.sin(th), y + sigma * r * math.cos(th)
        # heading after the first turn, th + sigma w dt turned: its sines and cosines once
        # for each number of steps turned (the same numbers as on the whole grid)
        h_turned = th + sigma * w * dt * steps
        s1, c1 = np.sin(h_turned)[turned], np.cos(h_turned)[turned]
        px, py = cx + sigma * r * s1, cy - sigma * r * c1  # on the first turning circle
        xs[0, a] = px + v * after * c1  # CS: straight on
        ys[0, a] = py + v * after * s1
        h2 = h_turned[turned] - sigma * w * after  # CC: the opposite turn, tangent to the first
        s2, c2 = s1.copy(), c1.copy()  # h2 is h1 exactly where the switch is still to come
        s2[~still], c2[~still] = np.sin(h2[~still]), np.cos(h2[~still])
        xs[1, a] = px + sigma * r * (s1 - s2)
        ys[1, a] = py - sigma * r * (c1 - c2)
    return xs, ys


def intercept(
    config: GameConfig,
    pursuer: tuple[float, float, float],
    path: tuple[np.ndarray, np.ndarray, bool],
    block: int = 24,
) -> Interception:
    """Earliest capture of an evader moving along ``path`` (its positions k steps from now)
    by the pursuer at ``pursuer``, over every CS and CC control that stays in the arena.
    Searched ``block`` steps at a time, stopping at the first block with a capture."""
    ex, ey, _ = path
    steps = len(ex) - 1
    x0, y0, x1, y1 = config.arena
    px, py, _ = pursuer
    # no path is shorter than the straight line: skip the steps it cannot reach in time
    reach = np.hypot(ex - px, ey - py) - config.capture_radius
    k_all = np.arange(len(ex))
    possible = np.flatnonzero((reach <= config.pursuer_speed * config.dt * k_all) & (k_all > 0))
    if len(possible) == 0:
        return Interception(False, steps, math.inf, (float(ex[-1]), float(ey[-1])), 1.0, 0, CS)
    k_first = int(possible[0])
    half_turn = math.ceil(math.pi / (config.pursuer_turn_rate * config.dt))
    n_switch = min(steps, half_turn) + 1
    left = np.zeros((2, 2, n_switch), dtype=bool)  # controls that already left the arena
    if k_first > 1:  # rolled out up to k_first - 1 only to know which left the arena
        xs, ys = rollouts(config, pursuer, np.arange(1, k_first), n_switch)
        left = np.any((xs < x0) | (xs > x1) | (ys < y0) | (ys > y1), axis=-1)
    for k0 in range(k_first, steps + 1, block):
        k = np.arange(k0, min(k0 + block, steps + 1))
        xs, ys = rollouts(config, pursuer, k, n_switch)
        out = (xs < x0) | (xs > x1) | (ys < y0) | (ys > y1)
        hit = np.hypot(xs - ex[k], ys - ey[k]) < config.capture_radius  # the env's rule
        first_hit = np.where(hit.any(-1), hit.argmax(-1), len(k))
        first_out = np.where(out.any(-1), out.argmax(-1), len(k))
        ok = ~left & (first_hit < len(k)) & (first_hit < first_out)
        if ok.any():
            when = np.where(ok, first_hit, len(k))
            kind, side, n = np.unravel_index(int(np.argmin(when)), when.shape)
            j = int(k[when[kind, side, n]])
            sigma = 1.0 if side == 0 else -1.0
            return Interception(
                True,
                j,
                j * config.dt,
                (float(ex[j]), float(ey[j])),
                sigma,
                int(n),
                CS if kind == 0 else CC,
            )
        left |= out.any(-1)
        if left.all():
            break
    return Interception(False, steps, math.inf, (float(ex[-1]), float(ey[-1])), 1.0, 0, CS)


def solve_start(config: GameConfig, start: Start) -> Interception:
    """The time-optimal interception from a 1v1 start of the paper's game."""
    if config.target is None:
        raise ValueError("the interception solver needs the paper's target-seeking evader")
    return intercept(config, start["pursuer_0"], evader_path(config, start["evader_0"]))


def inside_path(
    config: GameConfig, pose: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, bool]:
    """``evader_path`` up to the step before it leaves the arena, if it does (then it never
    reaches the target: out of the game, no car can capture it there)."""
    xs, ys, reached = evader_path(config, pose)
    x0, y0, x1, y1 = config.arena
    out = np.flatnonzero((xs < x0) | (xs > x1) | (ys < y0) | (ys > y1))
    if len(out):  # the evader would leave the arena: not the paper's game
        xs, ys, reached = xs[: out[0]], ys[: out[0]], False
    return xs, ys, reached


def capturable(config: GameConfig, start: Start) -> bool:
    """Condition 3 (the filter for ``twocars.starts.sample_start``): under optimal play the
    pursuer catches the evader before it reaches the target, both staying in the arena."""
    return intercept(config, start["pursuer_0"], inside_path(config, start["evader_0"])).capturable
