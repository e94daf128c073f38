"""``twocars.evasion.Evade`` (the classic game's wall-aware evader) compiled, for many
observations: the same numbers as the law's own ``__call__`` row by row (the same float
operations in the same order, and libm's trigonometry, which Python's ``math`` calls), so
that batched learners train against it as fast as against the other scripted laws."""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import TAU, inline, jit


@inline
def _room(x: float, y: float, heading: float, radius: float, inner: np.ndarray) -> float:
    """``twocars.evasion.room`` of one pose (its float branch)."""
    s, c = math.sin(heading), math.cos(heading)
    best = -np.inf
    for side in range(2):
        cx = x - radius * s if side == 0 else x + radius * s
        cy = y + radius * c if side == 0 else y - radius * c
        fit = min(min(min(cx - inner[0], inner[2] - cx), cy - inner[1]), inner[3] - cy)
        best = fit if side == 0 else max(best, fit)
    return best


@inline
def _viable(
    x: float, y: float, heading: float, radius: float, inner: np.ndarray, arena: np.ndarray,
    margin: float, along: np.ndarray, left: np.ndarray,
) -> bool:  # fmt: skip
    """``Evade.viable``: room now, or a held steering reaches room before leaving the walls."""
    if _room(x, y, heading, radius, inner) >= 0.0:
        return True
    c, s = math.cos(heading), math.sin(heading)
    x0, y0, x1, y1 = arena[0], arena[1], arena[2], arena[3]
    i0, j0, i1, j1 = inner[0], inner[1], inner[2], inner[3]
    mx, my, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 - margin, (y1 - y0) / 2 - margin
    ix, iy, hix, hiy = (i0 + i1) / 2, (j0 + j1) / 2, (i1 - i0) / 2, (j1 - j0) / 2
    for u in range(along.shape[1]):
        for k in range(along.shape[2]):
            px = x + c * along[0, u, k] - s * left[0, u, k]
            py = y + s * along[0, u, k] + c * left[0, u, k]
            if abs(px - mx) > hx or abs(py - my) > hy:
                break  # this steering leaves the walls first
            for circle in (1, 2):
                cx = x + c * along[circle, u, k] - s * left[circle, u, k]
                cy = y + s * along[circle, u, k] + c * left[circle, u, k]
                if abs(cx - ix) <= hix and abs(cy - iy) <= hiy:
                    return True
    return False


@inline
def _step(
    x: float, y: float, heading: float, steering: float, turn_rate: float, speed: float,
    dt: float,
) -> tuple[float, float, float]:  # fmt: skip
    """``Evade.step``."""
    w = steering * turn_rate
    h = heading + w * dt
    if w == 0.0:
        d = speed * dt
        return x + d * math.cos(heading), y + d * math.sin(heading), h
    r = speed / w
    return x + r * (math.sin(h) - math.sin(heading)), y - r * (math.cos(h) - math.cos(heading)), h


@jit
def evade_many(
    obs: np.ndarray, columns: np.ndarray, k: np.ndarray, inner: np.ndarray,
    arena: np.ndarray, along: np.ndarray, left: np.ndarray, steerings: np.ndarray,
    out: np.ndarray,
) -> None:  # fmt: skip
    """``Evade.__call__`` of each row of ``obs`` into ``out``. ``columns``: the indices of x,
    y, heading, x_rel, y_rel, psi, distance; ``k``: turn rate, speed, dt, the pursuer's
    turning radius, the trigger, the margin."""
    turn_rate, speed, dt, pursuer_radius, trigger, margin = k[0], k[1], k[2], k[3], k[4], k[5]
    radius = speed / turn_rate
    pi = math.pi
    order = np.empty(len(steerings), dtype=np.int64)
    for row in range(obs.shape[0]):
        x, y, th = (
            np.float64(obs[row, columns[0]]),
            np.float64(obs[row, columns[1]]),
            np.float64(obs[row, columns[2]]),
        )
        c, s = math.cos(th), math.sin(th)
        xr, yr = np.float64(obs[row, columns[3]]), np.float64(obs[row, columns[4]])
        px, py = x + c * yr - s * xr, y + s * yr + c * xr
        if np.float64(obs[row, columns[6]]) < trigger * pursuer_radius:  # swerve into its circle
            pth = th + np.float64(obs[row, columns[5]])
            lx, ly = -math.sin(pth), math.cos(pth)
            side = 1.0 if (x - px) * lx + (y - py) * ly >= 0 else -1.0
            ax, ay = px + side * pursuer_radius * lx, py + side * pursuer_radius * ly
        else:  # flee along the line of sight
            ax, ay = 2 * x - px, 2 * y - py
        error = (th - math.atan2(ay - y, ax - x) + pi) % TAU - pi  # twocars.observation.wrap
        wish = -error / (turn_rate * dt)  # twocars.policies.turn_toward
        wish = -1.0 if wish < -1.0 else 1.0 if wish > 1.0 else wish
        nx, ny, nh = _step(x, y, th, wish, turn_rate, speed, dt)
        if _viable(nx, ny, nh, radius, inner, arena, margin, along, left):
            out[row] = wish
            continue
        order[:] = np.argsort(np.abs(steerings - wish), kind="mergesort")  # stable
        chosen, best, best_room = np.nan, 0.0, -np.inf
        for j in range(len(order)):
            u = steerings[order[j]]
            nx, ny, nh = _step(x, y, th, u, turn_rate, speed, dt)
            if _viable(nx, ny, nh, radius, inner, arena, margin, along, left):
                chosen = u
                break
            room_u = _room(nx, ny, nh, radius, inner)
            if room_u > best_room:  # max(): the first of the largest
                best, best_room = u, room_u
        out[row] = best if np.isnan(chosen) else chosen
