"""The scripted evader's steering (``twocars.policies.SeekPoint.batch``) without libm where
the answer is certain.

``SeekPoint`` replans its shortest CS path (``twocars.dubins.best_cs_inside_batch``) at
every step, and its steering is a full turn (+-1) or straight on (0) for 99% of poses
(``docs/batched_step.md``); the in-between steering, the last step of a turn, needs the arc's
exact angle. The path's sines, cosines, arccosines and arctangents are libm's, one number
at a time without AVX-512: 1 ms for 4096 poses on the 2-core machines, more than half of
the Gymnasium vector env's own cost (measured). ``steer`` computes them by polynomials
instead, with every quantity the exact path compares (the centres, the tangent points, the
arcs' angles, the lengths, the circle's extreme points) and a margin far above their
polynomials' errors (``MARGIN``); where every comparison clears its margin, the exact path
makes the same choices, so its steering is the same +-1 or 0, bit for bit. The other poses
(the in-between steering, a comparison within its margin, a target on a turning circle, a
number not finite) take the exact path: 1.0% of the vector env's evader poses (measured).
``tests/test_fused_evader.py`` checks the steering on random poses, along games, with targets a hair
off a turning circle and arcs grazing a wall (and fails with the margin removed).
"""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.arctan import atan2 as _atan2
from twocars.fused.numbers import TAU, inline, jit

MARGIN = 1e-9
"""A comparison is settled here when its two sides differ by more than this, in radians or
pixels (the game's numbers: headings, poses of a few hundred pixels, radii of tens). The
polynomials' errors, carried through the path's arithmetic, stay below 1e-12 there (6e-14
measured on the centres and the tangents' headings over 400,000 random poses). A target
within a millionth of a turning circle's radius, where the arccosine's slope grows without
bound, goes to the exact path."""

_INV_TAU = 1.0 / TAU
_HALF_PI = math.pi / 2
_THREE_HALF_PI = 3 * math.pi / 2
_PIO2_HI = 1.5707963267948966  # pi / 2 = _PIO2_HI + _PIO2_LO to 1e-33
_PIO2_LO = 6.123233995736766e-17
_SIN = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(10))  # to r^19
_COS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(10))  # to r^18


@inline
def _horner10(z: float, c: tuple[float, ...]) -> float:
    """c[0] + c[1] z + ... + c[9] z^9, by Horner's rule."""
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = c
    p = c8 + z * c9
    p = c7 + z * p
    p = c6 + z * p
    p = c5 + z * p
    p = c4 + z * p
    p = c3 + z * p
    p = c2 + z * p
    p = c1 + z * p
    return c0 + z * p


@inline
def sin_cos_series(theta: float) -> tuple[float, float]:
    """sin and cos of |theta| <= a few turns, to about 1e-16 (Taylor series on [-pi/4, pi/4]
    after a reduction by quarter turns). No branch: SIMD code in a loop."""
    k = math.floor(theta / _HALF_PI + 0.5)
    r = (theta - k * _PIO2_HI) - k * _PIO2_LO
    r2 = r * r
    s, c = r * _horner10(r2, _SIN), _horner10(r2, _COS)
    q = int(k) & 3  # the quarter turns: sin = (s, c, -s, -c)[q], cos = (c, -s, -c, s)[q]
    odd = (q & 1) == 1
    sin_sign = -1.0 if (q & 2) == 2 else 1.0
    cos_sign = -1.0 if ((q + 1) & 2) == 2 else 1.0
    return (c if odd else s) * sin_sign, (s if odd else c) * cos_sign


@jit
def _sines(theta: np.ndarray, sin_cos: np.ndarray) -> None:
    """The first pass (SIMD code): each pose's sin and cos into ``sin_cos[0:2]``."""
    for k in range(len(theta)):
        sin_cos[0, k], sin_cos[1, k] = sin_cos_series(theta[k])


@inline
def _clear(a: float, b: float) -> bool:
    """a and b differ by more than ``MARGIN``: a comparison of them is settled."""
    return abs(a - b) > MARGIN


@inline
def _mod(v: float) -> float:
    """``twocars.dubins._mod_tau``(v): in [0, TAU] (its distances to 0 and TAU are
    compared with the margin: the exact value takes the same turn where both clear it)."""
    return v - TAU * np.floor(v * _INV_TAU)


@jit
def gather(
    obs: np.ndarray, alive: np.ndarray, ix: int, iy: int, ih: int, xyt: np.ndarray,
    playing: np.ndarray,
) -> None:  # fmt: skip
    """Each row's x, y and heading (entries ``ix``, ``iy``, ``ih`` of ``obs``, (n, SIZE): a
    column of the game's (n, cars, SIZE) observations, strided) as float64 into ``xyt``
    (3, n), and ``alive`` (a strided column too) into ``playing``: one pass where numpy's
    rows copied out and three ``astype`` took 0.13 ms at 4096 games, and contiguous arrays
    for the passes after it, which a strided one keeps from SIMD code (measured)."""
    for k in range(obs.shape[0]):
        xyt[0, k], xyt[1, k], xyt[2, k] = obs[k, ix], obs[k, iy], obs[k, ih]
        playing[k] = alive[k]


@jit
def steer(
    x: np.ndarray, y: np.ndarray, theta: np.ndarray, alive: np.ndarray, radius: float,
    tx: float, ty: float, rect: np.ndarray, step: float, out: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """``SeekPoint.batch``'s steering of each pose (1-d float64 arrays) into ``out`` where
    it is settled (+-1 or 0), 0 where not ``alive`` (a car out of its game), NaN where the
    exact path must decide; returns the indices of those (ascending). The passes, each a
    loop of its own (SIMD code), in one call."""
    n = len(x)
    sin_cos = np.empty((2, n))
    _sines(theta, sin_cos)
    paths = np.empty((2, 2, n))  # (length, alpha) of each turn
    flags = np.empty((2, 2, n), dtype=np.bool_)  # (inside, settled) of each turn
    _path(x, y, theta, sin_cos, radius, 1.0, tx, ty, rect, paths[0], flags[0])
    _path(x, y, theta, sin_cos, radius, -1.0, tx, ty, rect, paths[1], flags[1])
    rows = np.empty(n, dtype=np.intp)
    return rows[: _choose(x, y, theta, alive, step, paths, flags, out, rows)]


@jit
def _path(
    x: np.ndarray, y: np.ndarray, theta: np.ndarray, sin_cos: np.ndarray, radius: float,
    sigma: float, tx: float, ty: float, rect: np.ndarray, path: np.ndarray, flag: np.ndarray,
) -> None:  # fmt: skip
    """The second pass, for the turn ``sigma``, with no branch (SIMD code): the turning
    circle's centre, the path's length and arc (``twocars.fused.dubins``' ``_centres`` and
    ``_paths``' numbers, the arc as the angle from the car's heading to the tangent's, one
    arctangent where the exact path takes an arccosine and an arctangent), whether it stays
    inside the arena, and whether each comparison that decided those is settled
    (``MARGIN``)."""
    x0, y0, x1, y1 = rect[0], rect[1], rect[2], rect[3]
    r2 = radius * radius
    for k in range(len(theta)):  # & rather than and: no branch
        th = theta[k]
        cx = x[k] - (sigma * radius) * sin_cos[0, k]
        cy = y[k] + (sigma * radius) * sin_cos[1, k]
        dx, dy = tx - cx, ty - cy
        dc2 = dx * dx + dy * dy
        dc = math.sqrt(dc2)
        rest = dc2 - r2
        straight = math.sqrt(rest if rest > 0.0 else 0.0)
        # the tangent's heading, atan2(dy, dx) - sigma (arccos(radius / dc) - pi / 2), as a
        # direction (ux, uy) (times dc^2); the arc, that heading less the car's, by one atan2
        ux = dx * straight - sigma * radius * dy
        uy = dy * straight + sigma * radius * dx
        cross = sin_cos[1, k] * uy - sin_cos[0, k] * ux
        dot = sin_cos[1, k] * ux + sin_cos[0, k] * uy
        feasible = dc >= radius
        # settled: every compared pair's gap (the least of them) beyond MARGIN, and clear of
        # a target on the circle, where the arccosine's slope grows; NaN (a target on the
        # circle's centre) unsettled
        arc = _mod(sigma * _atan2(cross, dot))
        alpha = 0.0 if arc > TAU - 1e-9 else arc
        scale = radius / dc2
        ex = cx + scale * (radius * dx + sigma * straight * dy)
        ey = cy + scale * (radius * dy - sigma * straight * dx)
        right, top, left, bottom = cx + radius, cy + radius, cx - radius, cy - radius
        inside = feasible & (x0 <= ex) & (ex <= x1) & (y0 <= ey) & (ey <= y1)
        x_in, y_in = (x0 <= cx) & (cx <= x1), (y0 <= cy) & (cy <= y1)
        lo = th - sigma * _HALF_PI  # the start's angle; the end's turning right
        lo = lo - alpha if sigma < 0 else lo
        # each extreme point of the circle in the arena, or not swept by the arc
        e0 = _mod(0.0 - lo)
        e1 = _mod(_HALF_PI - lo)
        e2 = _mod(math.pi - lo)
        e3 = _mod(_THREE_HALF_PI - lo)
        gap = min(abs(dc - radius), arc, TAU - arc, abs(arc - (TAU - 1e-9)))
        gap = min(gap, abs(ex - x0), abs(ex - x1), abs(ey - y0), abs(ey - y1))
        gap = min(gap, abs(cx - x0), abs(cx - x1), abs(cy - y0), abs(cy - y1))
        gap = min(gap, abs(right - x0), abs(right - x1), abs(left - x0), abs(left - x1))
        gap = min(gap, abs(top - y0), abs(top - y1), abs(bottom - y0), abs(bottom - y1))
        gap = min(gap, e0, TAU - e0, e1, TAU - e1, e2, TAU - e2, e3, TAU - e3)
        gap = min(gap, abs(e0 - alpha), abs(e1 - alpha), abs(e2 - alpha), abs(e3 - alpha))
        ok = (gap > MARGIN) & ((dc - radius > 1e-6 * radius) | (dc < radius))
        ok &= (ex == ex) & (arc == arc)
        inside &= (e0 > alpha) | ((x0 <= right) & (right <= x1) & y_in)
        inside &= (e1 > alpha) | (x_in & (y0 <= top) & (top <= y1))
        inside &= (e2 > alpha) | ((x0 <= left) & (left <= x1) & y_in)
        inside &= (e3 > alpha) | (x_in & (y0 <= bottom) & (bottom <= y1))
        path[0, k] = radius * alpha + straight if feasible else np.inf
        path[1, k] = alpha
        flag[0, k] = inside
        flag[1, k] = ok


@jit
def _choose(
    x: np.ndarray, y: np.ndarray, theta: np.ndarray, alive: np.ndarray, step: float,
    paths: np.ndarray, flags: np.ndarray, out: np.ndarray, rows: np.ndarray,
) -> int:  # fmt: skip
    """The last pass: the path the exact one takes (an arc inside first, then the shorter)
    and its steering, where every comparison is settled; 0 for the cars not alive. The
    unsettled rows' indices go into ``rows``; returns how many."""
    unsettled = 0
    for k in range(len(x)):  # no branch but the selects (SIMD code)
        la, aa, lb, ab = paths[0, 0, k], paths[0, 1, k], paths[1, 0, k], paths[1, 1, k]
        ia, ib = flags[0, 0, k], flags[1, 0, k]
        ok = flags[0, 1, k] & flags[1, 1, k]
        ok &= (abs(x[k]) < 1e12) & (abs(y[k]) < 1e12) & (abs(theta[k]) < 100.0)  # finite
        ok &= (ia != ib) | (la == np.inf) | (lb == np.inf) | _clear(la, lb)
        take_b = (lb < la) if ia == ib else ib
        alpha = ab if take_b else aa
        straight_on = ok & (alpha < 1e-6) & _clear(alpha, 1e-6)
        full = ok & (alpha >= step) & _clear(alpha, step)
        turn = -1.0 if take_b else 1.0
        value = 0.0 if straight_on else (turn if full else np.nan)
        playing = alive[k]
        out[k] = value if playing else 0.0
        unsettled += playing & ~straight_on & ~full
    found = 0
    for k in range(len(x) if unsettled else 0):  # a loop of its own: the one above is SIMD
        if out[k] != out[k]:
            rows[found] = k
            found += 1
    return found
