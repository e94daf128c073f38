"""The paper's evader's known path compiled: ``baselines.optimal.evader_path``'s turn, step by
step, so that the start sets' filters (condition 3), which replay it for every candidate
start, do not spend their time in Python (most of their drawing time, measured).

The Python loop steers by ``SeekPoint``'s scalar path (``twocars.dubins.best_cs_inside``)
and tests the target with CPython's ``math.hypot``; neither has a compiled twin that is
equal to the last bit. The kernel takes only the answers that are certain: the steering
where ``twocars.fused.seek`` settles it (a full turn, +-1, or straight on, 0: every
comparison the path makes clears a margin far above the two computations' differences),
the target's test where the squared distance clears ``reach**2`` by ``MARGIN``. Anything
else (the last, partial step of a turn; a pose a hair from the target) it hands back to
the caller, which decides it as the Python loop does and goes on. The arcs are
``twocars.rules.arc_velocities``' float operations in their order, with libm's sine and
cosine (``math``'s). The positions are the Python loop's bit for bit (tested).
"""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import jit
from twocars.fused.seek import steer as settled_steering

TURNING, REACHED, STRAIGHT, UNSURE, UNSETTLED = 0, 1, 2, 3, 4
"""How ``turn`` stopped: ``steps`` taken, the target reached, on the straight (steering 0,
the rest in closed form); or the caller's to decide: the target's test too close to call,
or the steering not settled (the caller steers this pose, then calls again)."""
MARGIN = 1e-9
"""px: how far the distance must be from the target's reach for the kernel to decide it
(CPython's hypot and the squared distance differ by a few 1e-14 px here)."""


@jit
def turn(
    pose: np.ndarray, n: int, steps: int, speed: float, turn_rate: float, dt: float,
    radius: float, tx: float, ty: float, rect: np.ndarray, step: float, reach: float,
    xs: np.ndarray, ys: np.ndarray, tested: bool,
) -> tuple[int, int]:  # fmt: skip
    """Step the evader from ``pose`` (x, y, heading; updated in place), its ``n``-th position,
    writing positions ``n + 1 ..`` into ``xs``, ``ys``, while ``n < steps``: the target's
    test, then the steering, then the arc. ``tested``: the first pose's target test is
    done (the caller's, after ``UNSURE``). Returns (n, how it stopped)."""
    alive = np.ones(1, dtype=np.bool_)
    x, y, th, steering = np.empty(1), np.empty(1), np.empty(1), np.empty(1)
    near, far = (reach - MARGIN) ** 2, (reach + MARGIN) ** 2
    while n < steps:
        dx, dy = tx - pose[0], ty - pose[1]
        d2 = dx * dx + dy * dy
        if not tested:
            if d2 < near:
                return n, REACHED
            if d2 <= far:
                return n, UNSURE
        tested = False
        x[0], y[0], th[0] = pose[0], pose[1], pose[2]
        if len(settled_steering(x, y, th, alive, radius, tx, ty, rect, step, steering)):
            return n, UNSETTLED
        w = turn_rate * steering[0]
        if w == 0.0:
            return n, STRAIGHT
        half = 0.5 * w * dt  # twocars.rules.arc_velocities, for one car
        v = speed * math.sin(half) / half
        chord = pose[2] + half
        vx, vy = v * math.cos(chord), v * math.sin(chord)
        pose[0], pose[1], pose[2] = pose[0] + vx * dt, pose[1] + vy * dt, pose[2] + w * dt
        n += 1
        xs[n], ys[n] = pose[0], pose[1]
    return n, TURNING
