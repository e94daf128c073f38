"""The start sampler's draws and conditions (``twocars.starts.conditions_batch``) compiled.

``sample_poses`` draws candidates in bulk and keeps those meeting the paper's conditions
(about one in five of the paper game's). numpy's mask costs about 0.3 us a candidate (a
dozen whole-array operations, the nearest pursuer by ``argmin`` and ``take_along_axis``),
and the vector env's restarts, drawing a pool of 4096 starts every 60-ish steps at 4096
games, spent 0.14 ms a step on it (measured). Here each candidate is drawn
(``low + span * r``, numpy's operations) and tested car by car, the cheaper tests first,
stopping at its first failed condition. The comparisons numpy makes of libm's ``hypot``,
``cos`` and ``sin`` are made on squared distances and ``twocars.fused.seek``'s series
wherever the two sides differ by more than a billionth (their rounding errors are below
1e-15), and by libm's functions (``math``'s, which numpy's are on machines without AVX-512)
where not: the same starts in the same order (``tests/test_fused_starts.py``), 6x faster
(``sample_poses`` of 4096: 1.3 ms against numpy's 7.5, medians of 9, measured). Where
numpy's SIMD cosine and sine differ from libm's in the last bit, a candidate's fate can
differ only when its condition 2 is within a few ulps of its edge.
"""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import inline, jit
from twocars.fused.seek import sin_cos_series


@jit
def draw_starts(
    r: np.ndarray, low: np.ndarray, span: np.ndarray, n_p: int, bounds: np.ndarray,
    min_distance: float, capture_radius: float, has_target: bool, tx: float, ty: float,
    target_clearance: float, out: np.ndarray,
) -> int:  # fmt: skip
    """``sample_poses``' candidates ``low + span * r`` (``r`` (k, cars, 3) uniform numbers)
    that meet ``conditions_batch``, in order, into ``out`` (k, cars, 3); returns how many.
    ``bounds``: the walls moved in by the margin (x0 + m, y0 + m, x1 - m, y1 - m);
    ``target_clearance``: an evader's least distance to the target's centre (the car's and
    the target's radii plus the margin)."""
    lo_x, lo_y, hi_x, hi_y = bounds[0], bounds[1], bounds[2], bounds[3]
    k_all, cars = r.shape[0], r.shape[1]
    found = 0
    for k in range(k_all):
        for i in range(cars):  # numpy's order: span * r, then low + that
            for j in range(3):
                out[found, i, j] = low[j] + span[j] * r[k, i, j]
        good = _meets(out[found], n_p, lo_x, lo_y, hi_x, hi_y, min_distance,
                      capture_radius, has_target, tx, ty, target_clearance)  # fmt: skip
        found += good
    return found


@inline
def _by_squares(p: float, q: float) -> int:
    """1 where sqrt(p) > sqrt(q) surely, -1 where sqrt(p) < sqrt(q) surely (the squares
    differ by more than a billionth, far beyond their rounding: libm's ``hypot`` is within
    an ulp, a sum of squares within two), 0 where ``hypot`` must decide."""
    if p > q * (1.0 + 1e-9):
        return 1
    if p < q * (1.0 - 1e-9):
        return -1
    return 0


@inline
def _beyond(dx: float, dy: float, c: float, strict: bool) -> bool:
    """hypot(dx, dy) > c (``strict``) or >= c, as libm's ``hypot`` compares."""
    if c < 0.0:  # (the config's distances are >= 0)
        return True
    settled = _by_squares(dx * dx + dy * dy, c * c)
    if settled:
        return settled > 0
    d = math.hypot(dx, dy)
    return d > c if strict else d >= c


@inline
def _farther(dx: float, dy: float, ex: float, ey: float) -> bool:
    """hypot(dx, dy) > hypot(ex, ey), as libm's compare."""
    settled = _by_squares(dx * dx + dy * dy, ex * ex + ey * ey)
    if settled:
        return settled > 0
    return math.hypot(dx, dy) > math.hypot(ex, ey)


@inline
def _in_front(a: float, b: float, heading: float) -> bool:
    """a cos(heading) + b sin(heading) >= 0 with libm's cosine and sine, as numpy computes
    it: by ``twocars.fused.seek``'s series (within 1e-15) where the sum is clear of 0 by a
    billionth of |a| + |b|, else by libm's."""
    sin_h, cos_h = sin_cos_series(heading)
    dot, scale = a * cos_h + b * sin_h, 1e-9 * (abs(a) + abs(b))
    if dot > scale:
        return True
    if dot < -scale:
        return False
    return a * math.cos(heading) + b * math.sin(heading) >= 0.0


@inline
def _meets(
    pose: np.ndarray, n_p: int, lo_x: float, lo_y: float, hi_x: float, hi_y: float,
    min_distance: float, capture_radius: float, has_target: bool, tx: float, ty: float,
    target_clearance: float,
) -> bool:  # fmt: skip
    """One candidate (cars, 3) meets the conditions: the cheaper tests first, libm's
    functions only where a comparison is within a billionth of its edge."""
    cars = pose.shape[0]
    for i in range(cars):
        x, y = pose[i, 0], pose[i, 1]
        if not ((x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)):
            return False
    for e in range(n_p, cars):
        ex, ey = pose[e, 0], pose[e, 1]
        if has_target:
            if not _beyond(tx - ex, ty - ey, target_clearance, True):
                return False
            for p in range(n_p):  # condition 1
                if not _farther(tx - pose[p, 0], ty - pose[p, 1], tx - ex, ty - ey):
                    return False
        near = 0
        if n_p > 1:  # the first on ties, as argmin
            d_near = math.hypot(ex - pose[0, 0], ey - pose[0, 1])
            for p in range(1, n_p):
                d = math.hypot(ex - pose[p, 0], ey - pose[p, 1])
                if d < d_near:
                    near, d_near = p, d
        dx, dy = ex - pose[near, 0], ey - pose[near, 1]
        if not (_beyond(dx, dy, min_distance, False) and _beyond(dx, dy, capture_radius, True)):
            return False
        if not _in_front(dx, dy, pose[near, 2]):  # condition 2
            return False
    return True
