"""The observation kernel (``twocars.observation.relative``) compiled: every car of chosen
arenas observed, straight into float32; a 1v1 arena's pair of cars at once."""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.arctan import atan2_series, libm_bearing32, libm_eps32, round32
from twocars.fused.numbers import clip, inline, jit, wrap
from twocars.observation import index

# the observation's entries by name (numba takes module-level ints as constants)
_ENTRIES = (
    "eps eps_dot x_rel y_rel psi distance distance_rate target_angle target_distance "
    "opponent_target_distance x y heading los_rate"
)
EPS, EPS_DOT, X_REL, Y_REL, PSI, D, D_RATE, T_ANGLE, T_DIST, O_T_DIST, X, Y, HEADING, LOS = (
    int(k) for k in index(*_ENTRIES.split())
)


@inline
def _targets(
    j: int, a: int, c: int, x: np.ndarray, y: np.ndarray, has_target: bool, k: np.ndarray,
    target_distance: np.ndarray, bearings: np.ndarray,
) -> None:  # fmt: skip
    """Each car's distance to the target, and the arguments of its bearing's arctangent."""
    tx, ty = k[0], k[1]
    for i in range(c):
        if has_target:
            tdx, tdy = tx - x[a, i], ty - y[a, i]
            bearings[1, j, i] = tdy
            bearings[3, j, i] = tdx
            target_distance[a, i] = math.sqrt(tdx * tdx + tdy * tdy)
        else:
            target_distance[a, i] = 0.0


@inline
def _observe_arena(
    j: int, a: int, c: int, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
    cos: np.ndarray, sin: np.ndarray, speed: np.ndarray, opp_speed: np.ndarray,
    turn: np.ndarray, opponent: np.ndarray, has_target: bool, k: np.ndarray, obs: np.ndarray,
    distance: np.ndarray, target_distance: np.ndarray, bearings: np.ndarray,
) -> None:  # fmt: skip
    """``twocars.observation.relative`` of the cars of arena ``a`` into ``obs[j]`` (see
    ``observe``)."""
    rate_max, min_distance = k[2], k[3]
    _targets(j, a, c, x, y, has_target, k, target_distance, bearings)
    for i in range(c):
        o = opponent[a, i]
        sx, sy, sth = x[a, i], y[a, i], heading[a, i]
        sv, ov = speed[i], opp_speed[i]
        co, si, oc, os_ = cos[a, i], sin[a, i], cos[a, o], sin[a, o]
        dx = x[a, o] - sx
        dy = y[a, o] - sy
        x_rel = co * dy - si * dx  # Eqs 21-23's frame
        y_rel = co * dx + si * dy
        d = math.sqrt(dx * dx + dy * dy)  # Eq. 42
        d_safe = d if d > min_distance else min_distance
        dvx = ov * oc - sv * co
        dvy = ov * os_ - sv * si
        los_rate = clip((dx * dvy - dy * dvx) / (d_safe * d_safe), -rate_max, rate_max)
        bearings[0, j, i] = -x_rel  # eps = atan2(-x_rel, y_rel)
        bearings[2, j, i] = y_rel
        row = obs[j, i]
        row[EPS_DOT] = clip(turn[a, i] - los_rate, -rate_max, rate_max)
        row[X_REL] = x_rel
        row[Y_REL] = y_rel
        row[PSI] = wrap(heading[a, o] - sth)
        row[D] = d
        row[D_RATE] = (dx * dvx + dy * dvy) / d_safe  # Eq. 44
        row[T_DIST] = target_distance[a, i]
        row[O_T_DIST] = target_distance[a, o]
        row[X] = sx
        row[Y] = sy
        row[HEADING] = wrap(sth)
        row[LOS] = los_rate
        distance[a, i] = d


@inline
def _observe_pair(
    j: int, a: int, x: np.ndarray, y: np.ndarray, heading: np.ndarray, cos: np.ndarray,
    sin: np.ndarray, speed: np.ndarray, turn: np.ndarray, has_target: bool, k: np.ndarray,
    obs: np.ndarray, distance: np.ndarray, target_distance: np.ndarray,
    bearings: np.ndarray,
) -> None:  # fmt: skip
    """``_observe_arena`` of a 1v1 arena, whose two cars observe each other: they share the
    distance, closing speed and line of sight, each computed once (as
    ``twocars.observation.relative_pair``; the numbers are the same, negation being exact)."""
    rate_max, min_distance = k[2], k[3]
    _targets(j, a, 2, x, y, has_target, k, target_distance, bearings)
    sx, sy, sth, ox, oy, oth = x[a, 0], y[a, 0], heading[a, 0], x[a, 1], y[a, 1], heading[a, 1]
    co, si, oc, os_ = cos[a, 0], sin[a, 0], cos[a, 1], sin[a, 1]
    dx = ox - sx
    dy = oy - sy
    d = math.sqrt(dx * dx + dy * dy)  # Eq. 42
    d_safe = d if d > min_distance else min_distance
    dvx = speed[1] * oc - speed[0] * co
    dvy = speed[1] * os_ - speed[0] * si
    d_rate = (dx * dvx + dy * dvy) / d_safe  # Eq. 44, the same seen from either car
    los_rate = clip((dx * dvy - dy * dvx) / (d_safe * d_safe), -rate_max, rate_max)
    x_rel, y_rel = co * dy - si * dx, co * dx + si * dy
    ox_rel, oy_rel = oc * -dy - os_ * -dx, oc * -dx + os_ * -dy
    bearings[0, j, 0], bearings[2, j, 0] = -x_rel, y_rel
    bearings[0, j, 1], bearings[2, j, 1] = -ox_rel, oy_rel
    t0, t1 = target_distance[a, 0], target_distance[a, 1]
    for i in range(2):
        row = obs[j, i]
        if i == 0:
            row[X_REL], row[Y_REL], row[PSI] = x_rel, y_rel, wrap(oth - sth)
            row[T_DIST], row[O_T_DIST], row[X], row[Y] = t0, t1, sx, sy
            row[HEADING] = wrap(sth)
        else:
            row[X_REL], row[Y_REL], row[PSI] = ox_rel, oy_rel, wrap(sth - oth)
            row[T_DIST], row[O_T_DIST], row[X], row[Y] = t1, t0, ox, oy
            row[HEADING] = wrap(oth)
        row[EPS_DOT] = clip(turn[a, i] - los_rate, -rate_max, rate_max)
        row[D] = d
        row[D_RATE] = d_rate
        row[LOS] = los_rate
        distance[a, i] = d


@jit
def observe(
    rows: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray, cos: np.ndarray,
    sin: np.ndarray, speed: np.ndarray, opp_speed: np.ndarray, turn: np.ndarray,
    opponent: np.ndarray, has_target: bool, k: np.ndarray, obs: np.ndarray,
    distance: np.ndarray, target_distance: np.ndarray, bearings: np.ndarray,
) -> None:  # fmt: skip
    """``twocars.observation.relative`` of every car of arenas ``rows`` to its ``opponent``
    (a car index per car; ``speed``, ``opp_speed``: per car of an arena), written as float32
    into ``obs[j]`` for ``rows[j]``, with the game's ``constants`` ``k``; the float64
    distances (to the opponent, to the target) into ``distance`` and ``target_distance``
    (indexed like ``x``), for the rewards and the next step. The two angles that need an
    arctangent, eps and the target's angle, are left to ``bearings``: their arguments go
    into ``bearings[:, j, i]``: (eps's y, the target's y, eps's x, the target's x)."""
    c = x.shape[1]
    for j in range(len(rows)):
        if c == 2:
            _observe_pair(
                j, rows[j], x, y, heading, cos, sin, speed, turn, has_target, k, obs,
                distance, target_distance, bearings,
            )  # fmt: skip
        else:
            _observe_arena(
                j, rows[j], c, x, y, heading, cos, sin, speed, opp_speed, turn, opponent,
                has_target, k, obs, distance, target_distance, bearings,
            )  # fmt: skip


@jit
def bearings(
    rows: np.ndarray, heading: np.ndarray, has_target: bool, obs: np.ndarray, args: np.ndarray
) -> None:
    """``observe``'s two arctangents and their entries of ``obs``: eps and the target's angle
    (0 without a target), bit for bit ``math.atan2``'s (``twocars.fused.arctan``). ``args``
    (6, rows, cars): their arguments (eps's y, the target's y, eps's x, the target's x), as
    ``observe`` wrote them, and room for the series' two values."""
    m = 2 if has_target else 1
    size = len(rows) * heading.shape[1]
    r = args[4 : 4 + m].reshape(-1)
    atan2_series(args[0:m].reshape(-1), args[2 : 2 + m].reshape(-1), r)
    value = np.empty(m * size, dtype=np.float32)
    settled = np.empty(m * size, dtype=np.bool_)
    round32(r, heading[rows].reshape(-1), size, value, settled)
    c = heading.shape[1]
    for j in range(len(rows)):
        for i in range(c):
            q = j * c + i
            obs[j, i, EPS] = value[q] if settled[q] else libm_eps32(args[0, j, i], args[2, j, i])
            if not has_target:
                obs[j, i, T_ANGLE] = 0.0
            elif settled[size + q]:
                obs[j, i, T_ANGLE] = value[size + q]
            else:
                h = heading[rows[j], i]
                obs[j, i, T_ANGLE] = libm_bearing32(h, args[1, j, i], args[3, j, i])
