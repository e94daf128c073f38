"""The start sampler's conditions (``twocars.starts.conditions_batch``) in one compiled pass.

``sample_poses`` draws candidates in bulk and keeps those meeting the paper's conditions;
numpy's mask costs about 0.3 us a candidate (a dozen whole-array operations, the nearest
pursuer by ``argmin`` and ``take_along_axis``), so the vector env's restarts, drawing a pool
of 4096 starts every 60-ish steps, spent 0.16 ms a step on it at 4096 games (measured).
Here each candidate is tested car by car with the same float operations in the same order
(``math.hypot``, ``math.cos`` and ``math.sin``: libm's, as numpy's are on machines without
AVX-512), stopping at its first failed condition: the same mask (``tests/test_starts.py``).
Where numpy's SIMD cosine and sine differ from libm's in the last bit, a candidate's fate
can differ only when its condition 2 is within a few ulps of its edge.
"""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import inline, jit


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
def _meets(
    pose: np.ndarray, n_p: int, lo_x: float, lo_y: float, hi_x: float, hi_y: float,
    min_distance: float, capture_radius: float, has_target: bool, tx: float, ty: float,
    target_clearance: float,
) -> bool:  # fmt: skip
    """One candidate (cars, 3) meets the conditions: the cheaper tests first, the cosine and
    sine of condition 2 last."""
    cars = pose.shape[0]
    for i in range(cars):
        x, y = pose[i, 0], pose[i, 1]
        if not ((x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)):
            return False
    for e in range(n_p, cars):
        ex, ey = pose[e, 0], pose[e, 1]
        if has_target:
            d_e = math.hypot(tx - ex, ty - ey)
            if not d_e > target_clearance:
                return False
            for p in range(n_p):  # condition 1
                if not math.hypot(tx - pose[p, 0], ty - pose[p, 1]) > d_e:
                    return False
        near, d_near = 0, math.hypot(ex - pose[0, 0], ey - pose[0, 1])
        for p in range(1, n_p):  # the first on ties, as argmin
            d = math.hypot(ex - pose[p, 0], ey - pose[p, 1])
            if d < d_near:
                near, d_near = p, d
        if not ((d_near >= min_distance) & (d_near > capture_radius)):
            return False
        nx, ny, nth = pose[near, 0], pose[near, 1], pose[near, 2]
        if not (ex - nx) * math.cos(nth) + (ey - ny) * math.sin(nth) >= 0.0:  # condition 2
            return False
    return True
