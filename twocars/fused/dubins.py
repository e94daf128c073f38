"""``twocars.dubins.best_cs_inside_batch`` compiled: the scripted evader's shortest CS paths
that stay inside the arena, for many poses, in two passes around numpy's trigonometry.

numpy computes the sines, cosines, arccosines and arctangents (its SIMD code, the numbers
of the numpy version); the kernels do the rest of the arithmetic in the numpy version's
order, one pose at a time, with no temporaries. The two give the same paths bit for bit
(tested). ``exact_steering``: the same passes for a few poses in one call, with libm's
functions (the single env's ``math``), for the poses ``twocars.fused.seek`` leaves to the
exact path.
"""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import TAU, inline, jit

_INV_TAU = 1.0 / TAU
_HALF_PI = math.pi / 2
_EXTREMES = np.array([k * math.pi / 2 for k in range(4)])  # the circle's extreme points' angles


@jit
def _centres(
    x: np.ndarray, y: np.ndarray, sin_t: np.ndarray, cos_t: np.ndarray, radius: float,
    tx: float, ty: float, out: np.ndarray,
) -> None:  # fmt: skip
    """For each turning direction s (0: left, 1: right): the turning circle's centre cx, cy
    and the target seen from it dx, dy, dc2, and R / dc clipped to [-1, 1] (arccos's
    argument), into ``out[s, 0:6]``."""
    for s in range(2):
        sigma = 1.0 if s == 0 else -1.0
        for k in range(len(x)):
            cx = x[k] - (sigma * radius) * sin_t[k]
            cy = y[k] + (sigma * radius) * cos_t[k]
            dx, dy = tx - cx, ty - cy
            dc2 = dx * dx + dy * dy
            r = radius / math.sqrt(dc2)  # inf at the centre: clipped to 1, as numpy's
            r = r if r > -1.0 else -1.0
            out[s, 0, k], out[s, 1, k], out[s, 2, k] = cx, cy, dx
            out[s, 3, k], out[s, 4, k], out[s, 5, k] = dy, dc2, r if r < 1.0 else 1.0


@inline
def _mod_tau(angle: float) -> float:
    return angle - TAU * math.floor(angle * _INV_TAU)


@jit
def _paths(
    x: np.ndarray, theta: np.ndarray, radius: float, rect: np.ndarray, parts: np.ndarray,
    gamma: np.ndarray, beta: np.ndarray, extremes: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """The paths from ``_centres``'s parts and numpy's ``gamma`` (arccos) and ``beta``
    (arctan2): (length, sigma, alpha, inside) of the chosen one into ``out[0:4]``."""
    x0, y0, x1, y1 = rect[0], rect[1], rect[2], rect[3]
    r2 = radius**2
    for k in range(len(x)):
        la = aa = lb = ab = 0.0
        ia = ib = False
        for s in range(2):
            sigma = 1.0 if s == 0 else -1.0
            cx, cy, dx, dy, dc2 = (
                parts[s, 0, k],
                parts[s, 1, k],
                parts[s, 2, k],
                parts[s, 3, k],
                parts[s, 4, k],
            )
            dc = math.sqrt(dc2)
            feasible = dc >= radius
            final = beta[s, k] - sigma * (gamma[s, k] - _HALF_PI)
            alpha = _mod_tau(sigma * (final - theta[k]))
            if alpha > TAU - 1e-9:
                alpha = 0.0
            rest = dc2 - r2
            straight = math.sqrt(rest if rest > 0.0 else 0.0)
            length = radius * alpha + straight if feasible else np.inf
            scale = radius / dc2
            ex = cx + scale * (radius * dx + sigma * straight * dy)
            ey = cy + scale * (radius * dy - sigma * straight * dx)
            inside = feasible and x0 <= ex and ex <= x1 and y0 <= ey and ey <= y1
            lo = theta[k] - sigma * _HALF_PI  # the start's angle
            if sigma < 0:
                lo = lo - alpha  # the end's: the swept range is [end, start]
            x_in, y_in = x0 <= cx and cx <= x1, y0 <= cy and cy <= y1
            right, top, left, bottom = cx + radius, cy + radius, cx - radius, cy - radius
            if inside:  # each extreme point in the arena, or not swept (tested in that order)
                inside = (x0 <= right and right <= x1 and y_in) or _mod_tau(
                    extremes[0] - lo
                ) > alpha
            if inside:
                inside = (x_in and y0 <= top and top <= y1) or _mod_tau(extremes[1] - lo) > alpha
            if inside:
                inside = (x0 <= left and left <= x1 and y_in) or _mod_tau(extremes[2] - lo) > alpha
            if inside:
                inside = (x_in and y0 <= bottom and bottom <= y1) or _mod_tau(
                    extremes[3] - lo
                ) > alpha
            if s == 0:
                la, aa, ia = length, alpha, inside
            else:
                lb, ab, ib = length, alpha, inside
        take_b = (lb < la) if ia == ib else ib  # an arc inside first, then the shorter
        out[0, k] = lb if take_b else la
        out[1, k] = -1.0 if take_b else 1.0
        out[2, k] = ab if take_b else aa
        out[3, k] = 1.0 if (ib if take_b else ia) else 0.0


def best_cs_inside_batch(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    radius: float,
    tx: float,
    ty: float,
    rect: tuple[float, float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``twocars.dubins.best_cs_inside_batch``, the same numbers: (length, sigma, alpha,
    inside) arrays."""
    flat = all(  # the common case (a few rows of an evader's poses): no broadcast's cost
        isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == np.float64 and v.flags.c_contiguous
        for v in (x, y, theta)
    ) and len(x) == len(y) == len(theta)
    if not flat:  # one pose per entry (the kernels read them as flat arrays)
        x, y, theta = (
            np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
            for v in np.broadcast_arrays(x, y, theta)
        )
    parts = np.empty((2, 6, len(x)))
    _centres(x, y, np.sin(theta), np.cos(theta), float(radius), float(tx), float(ty), parts)
    with np.errstate(invalid="ignore", divide="ignore"):
        gamma = np.arccos(parts[:, 5])
    beta = np.arctan2(parts[:, 3], parts[:, 2])
    out = np.empty((4, len(x)))
    rect_array = np.array(rect, dtype=np.float64)
    _paths(x, theta, float(radius), rect_array, parts, gamma, beta, _EXTREMES, out)
    return out[0], out[1], out[2], out[3].astype(bool)


@inline
def _turn_share(alpha: float, step: float) -> float:
    """min(alpha / step, 1) as numpy's ``minimum`` (NaN stays NaN)."""
    r = alpha / step
    return 1.0 if r > 1.0 else r


@jit
def exact_steering(
    x: np.ndarray, y: np.ndarray, theta: np.ndarray, rows: np.ndarray, radius: float,
    tx: float, ty: float, rect: np.ndarray, step: float, out: np.ndarray,
) -> None:  # fmt: skip
    """``SeekPoint``'s steering of the poses ``rows`` into ``out[rows]``: ``_centres`` and
    ``_paths`` with libm's sine, cosine, arccosine and arctangent, one number at a time (the
    functions of ``math``, which numpy's are where it has no SIMD code of its own: tested),
    then a full turn up to the tangent, 0 on it. One call for the ~1% of an evader's poses
    that need the exact path: numpy's fixed cost per call was most of theirs (measured)."""
    m = len(rows)
    xs, ys, ts, sin_t, cos_t = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for j in range(m):
        xs[j], ys[j], ts[j] = x[rows[j]], y[rows[j]], theta[rows[j]]
        sin_t[j], cos_t[j] = math.sin(ts[j]), math.cos(ts[j])
    parts = np.empty((2, 6, m))
    _centres(xs, ys, sin_t, cos_t, radius, tx, ty, parts)
    gamma, beta = np.empty((2, m)), np.empty((2, m))
    for s in range(2):
        for j in range(m):
            gamma[s, j] = math.acos(parts[s, 5, j])  # clipped to [-1, 1] by _centres
            beta[s, j] = math.atan2(parts[s, 3, j], parts[s, 2, j])
    path = np.empty((4, m))
    _paths(xs, ts, radius, rect, parts, gamma, beta, _EXTREMES, path)
    for j in range(m):  # SeekPoint._exact's where(alpha < 1e-6, 0, sigma min(alpha / step, 1))
        alpha, turn = path[2, j], _turn_share(path[2, j], step)
        out[rows[j]] = 0.0 if alpha < 1e-6 else path[1, j] * turn
