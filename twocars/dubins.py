"""Shortest paths of a Dubins car (constant speed, bounded turn radius R) to a point.

From pose (x, y, theta) to a point T with free final heading, the shortest path is a turn
at the minimum radius followed by a straight line (type CS), or for points close beside the
car two turns (CC). ``cs_path`` gives the CS path in each turning direction: the turning
circle's centre is c = p + sigma R (-sin theta, cos theta) (sigma = +1 left, -1 right); if T is
outside it, the straight leaves the circle at the tangent point, after an arc of alpha. A
point inside one circle is always outside the other, so one CS path always exists.
"""

from __future__ import annotations

import math

import numpy as np

from twocars import fused
from twocars.fused import dubins as fused_dubins

TAU = 2.0 * math.pi


def cs_path(
    x: float, y: float, theta: float, radius: float, tx: float, ty: float, sigma: int
) -> tuple[float, float] | None:
    """(arc angle alpha in [0, 2 pi), straight length) of the CS path turning ``sigma``,
    or None if T lies inside that turning circle."""
    cx = x - sigma * radius * math.sin(theta)
    cy = y + sigma * radius * math.cos(theta)
    dc = math.hypot(tx - cx, ty - cy)
    if dc < radius:
        return None
    beta = math.atan2(ty - cy, tx - cx)
    gamma = math.acos(radius / dc) if dc > 0 else 0.0
    final_heading = beta - sigma * (gamma - math.pi / 2)
    alpha = (sigma * (final_heading - theta)) % TAU
    if alpha > TAU - 1e-9:  # already on the tangent: no turn
        alpha = 0.0
    return alpha, math.sqrt(max(dc * dc - radius * radius, 0.0))


def arc_inside(
    x: float,
    y: float,
    theta: float,
    radius: float,
    sigma: int,
    alpha: float,
    rect: tuple[float, float, float, float],
) -> bool:
    """Whether the arc from (x, y, theta), turning ``sigma`` through ``alpha``, stays inside
    ``rect`` = (x_min, y_min, x_max, y_max): its end and every extreme point it sweeps."""
    x0, y0, x1, y1 = rect
    cx = x - sigma * radius * math.sin(theta)
    cy = y + sigma * radius * math.cos(theta)
    start = math.atan2(y - cy, x - cx)
    end = start + sigma * alpha
    ex, ey = cx + radius * math.cos(end), cy + radius * math.sin(end)
    if not (x0 <= ex <= x1 and y0 <= ey <= y1):
        return False
    lo, hi = (start, end) if sigma > 0 else (end, start)
    k = math.ceil(lo / (math.pi / 2))
    while k * math.pi / 2 <= hi:  # the circle's leftmost, lowest, ... points on the arc
        px = cx + radius * round(math.cos(k * math.pi / 2))
        py = cy + radius * round(math.sin(k * math.pi / 2))
        if not (x0 <= px <= x1 and y0 <= py <= y1):
            return False
        k += 1
    return True


def best_cs_inside(
    x: float,
    y: float,
    theta: float,
    radius: float,
    tx: float,
    ty: float,
    rect: tuple[float, float, float, float],
) -> tuple[float, int, float, bool]:
    """(length, sigma, alpha, inside) of the shortest CS path to (tx, ty) that stays inside
    ``rect`` (the straight part joins two points of a convex rectangle, so only the arc can
    leave it); if none stays inside, the shortest one with ``inside=False``."""
    options = []
    for sigma in (1, -1):
        path = cs_path(x, y, theta, radius, tx, ty, sigma)
        if path is not None:
            options.append((radius * path[0] + path[1], sigma, path[0]))
    options.sort()
    for length, sigma, alpha in options:  # the shorter first: most often it stays inside
        if arc_inside(x, y, theta, radius, sigma, alpha, rect):
            return length, sigma, alpha, True
    length, sigma, alpha = options[0]
    return length, sigma, alpha, False


def best_cs_inside_batch(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    radius: float,
    tx: float,
    ty: float,
    rect: tuple[float, float, float, float],
    compiled: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``best_cs_inside`` for arrays of poses: (length, sigma, alpha, inside) arrays.
    ``compiled``: by ``twocars.fused.dubins`` (the same numbers, 10x faster at 4096 poses,
    measured; the default where numba is installed) or by numpy (False)."""
    if fused.ENABLED if compiled is None else compiled:
        return fused_dubins.best_cs_inside_batch(x, y, theta, radius, tx, ty, rect)
    x0, y0, x1, y1 = rect
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    options = []
    for sigma in (1.0, -1.0):
        cx = x - (sigma * radius) * sin_t
        cy = y + (sigma * radius) * cos_t
        dx, dy = tx - cx, ty - cy
        dc2 = dx * dx + dy * dy
        dc = np.sqrt(dc2)
        feasible = dc >= radius
        with np.errstate(invalid="ignore", divide="ignore"):
            gamma = np.arccos(np.clip(radius / dc, -1.0, 1.0))
        final = np.arctan2(dy, dx) - sigma * (gamma - math.pi / 2)
        alpha = _mod_tau(sigma * (final - theta))
        alpha = np.where(alpha > TAU - 1e-9, 0.0, alpha)
        straight = np.sqrt(np.maximum(dc2 - radius**2, 0.0))
        length = np.where(feasible, radius * alpha + straight, np.inf)
        # arc_inside, for arrays, without trigonometry: the arc ends at the tangent point,
        # at angle beta - sigma gamma on the circle (cos beta = dx / dc, cos gamma = R / dc,
        # sin gamma = straight / dc), and starts at the car, at angle theta - sigma pi / 2
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = radius / dc2
        ex = cx + scale * (radius * dx + sigma * straight * dy)
        ey = cy + scale * (radius * dy - sigma * straight * dx)
        inside = feasible & (x0 <= ex) & (ex <= x1) & (y0 <= ey) & (ey <= y1)
        lo = theta - sigma * (math.pi / 2)  # the start's angle
        if sigma < 0:
            lo = lo - alpha  # the end's: the swept range is [end, start]
        # the circle's extreme points (angles 0, pi/2, pi, 3 pi/2) the arc sweeps
        x_in, y_in = (x0 <= cx) & (cx <= x1), (y0 <= cy) & (cy <= y1)
        right, top, left, bottom = cx + radius, cy + radius, cx - radius, cy - radius
        extreme_in = (
            (x0 <= right) & (right <= x1) & y_in,
            x_in & (y0 <= top) & (top <= y1),
            (x0 <= left) & (left <= x1) & y_in,
            x_in & (y0 <= bottom) & (bottom <= y1),
        )
        for k, point_in in enumerate(extreme_in):
            inside &= (_mod_tau(k * math.pi / 2 - lo) > alpha) | point_in  # not swept, or in
        options.append((length, alpha, inside))
    (la, aa, ia), (lb, ab, ib) = options
    take_b = np.where(ia == ib, lb < la, ib)  # an arc inside first, then the shorter
    return (
        np.where(take_b, lb, la),
        np.where(take_b, -1.0, 1.0),
        np.where(take_b, ab, aa),
        np.where(take_b, ib, ia),
    )


def _mod_tau(angle: np.ndarray) -> np.ndarray:
    """``angle % TAU`` for arrays: 5x cheaper than np.mod and equal to it except within an
    ulp of a multiple of TAU, where 0 may come out as TAU or TAU as a tiny negative. Both
    callers compare with an arc's angle, and an angle that close is the arc's own end (a
    full turn counts as none; an extreme point there is the start or end point, checked
    anyway), so the outcome is the same."""
    return angle - TAU * np.floor(angle * (1.0 / TAU))
