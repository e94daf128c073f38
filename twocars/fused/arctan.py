"""The observation's arctangents, rounded to float32 exactly as libm's are.

An observation keeps eps (``atan2(-x_rel, y_rel)``) and the target's angle
(``wrap(heading - atan2(tdy, tdx))``) as float32. Without AVX-512, numpy's ``arctan2`` is
libm's, one number at a time: 37 ns a number on the 2-core machines, a sixth of a batched
step (measured). Here an arctangent is a polynomial instead (one division, no call, SIMD
code: 8 ns a number; with the rounding, ``bearings`` of 4096 arenas takes 0.28-0.32 ms
against numpy's 1.06-1.08, measured), with a bound on its error: where every value the bound
allows rounds to one float32, that float32 is the one libm's value rounds to (the steps
after the arctangent, the subtraction from the heading and ``wrap``, being monotone);
where not (one number in ten thousand or so, and a car on its target or its opponent, and
any number not finite), libm's ``atan2`` is called. So the observations are bit for bit
those of ``math.atan2``, which the single env uses (``tests/test_fused.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev, polynomial

from twocars.fused.numbers import inline, jit, wrap

DEGREE = 15
"""The degree in s = t^2 of the polynomial p with atan(t) = t p(t^2) over t in [0, 1]: its
truncation error is 5.5e-14 (the series' nearest singularity is s = -1)."""
ERROR = 1e-11
"""A bound on the relative error of ``atan2_series`` (the polynomial, its rounding, the
division and the reduction to [0, pi/4]): 180 times the largest measured over 2 million
random numbers (``tests/test_fused.py`` checks a margin of 100)."""


def _coefficients(degree: int) -> tuple[float, ...]:
    """p's monomial coefficients in s, from its Chebyshev interpolant over s in [0, 1]."""

    def f(u: Any) -> Any:  # atan(t) / t at s = t^2 = (u + 1) / 2
        t = np.sqrt((u + 1.0) / 2.0)
        return np.arctan(t) / np.where(t > 0.0, t, 1.0) + (t == 0.0)

    in_u = chebyshev.cheb2poly(chebyshev.chebinterpolate(f, degree))
    in_s = np.zeros(1)
    for c in in_u[::-1]:  # Horner's composition with u = 2 s - 1
        in_s = polynomial.polyadd(polynomial.polymul(in_s, [-1.0, 2.0]), [c])
    return tuple(float(c) for c in in_s)


_C = _coefficients(DEGREE)
_HALF_PI = math.pi / 2


@inline
def atan2(y: float, x: float) -> float:
    """atan2(y, x) within ``ERROR`` (relative) for finite numbers not both zero."""
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15 = _C
    ax, ay = abs(x), abs(y)
    t = min(ax, ay) / max(ax, ay)  # in [0, 1]
    s = t * t
    s2 = s * s
    s4 = s2 * s2
    p = (  # Estrin's scheme: a quarter of Horner's chain of dependent operations
        (c0 + c1 * s + (c2 + c3 * s) * s2)
        + (c4 + c5 * s + (c6 + c7 * s) * s2) * s4
        + ((c8 + c9 * s + (c10 + c11 * s) * s2) + (c12 + c13 * s + (c14 + c15 * s) * s2) * s4)
        * (s4 * s4)
    )
    r = t * p
    r = _HALF_PI - r if ay > ax else r
    r = math.pi - r if x < 0.0 else r
    return math.copysign(r, y)


@jit
def atan2_series(y: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``atan2`` of 1-d arrays into ``out``; NaN where both are zero or either is not
    finite. No branch: numba makes it SIMD code."""
    for i in range(len(y)):
        yi, xi = y[i], x[i]
        # NaN for a number not finite (0 * inf), where min and max might hide it
        out[i] = atan2(yi, xi) * (1.0 + 0.0 * xi + 0.0 * yi)


@inline
def _one_float32(lo: float, hi: float) -> bool:
    """lo and hi round to one float32, of one sign (no branch)."""
    return (np.float32(lo) == np.float32(hi)) & ((lo < 0.0) == (hi < 0.0))


@jit
def round32(
    r: np.ndarray, heading: np.ndarray, n_eps: int, value: np.ndarray, settled: np.ndarray
) -> None:
    """The float32s of 1-d arrays of ``atan2_series`` values ``r``: its first ``n_eps`` are
    eps (float32(r)), the rest the target's bearings from ``heading`` (float32(wrap(heading
    - r)), ``heading`` aligned with them); ``settled``: whether the bound settles the
    float32 (else libm's ``atan2`` must). No branch: numba makes it SIMD code."""
    for q in range(n_eps):
        v = r[q]
        e = ERROR * abs(v)
        value[q] = np.float32(v)
        settled[q] = _one_float32(v - e, v + e)
    for q in range(n_eps, len(r)):
        v, h = r[q], heading[q - n_eps]
        e = ERROR * abs(v)
        value[q] = np.float32(wrap(h - v))
        settled[q] = _one_float32(wrap(h - (v + e)), wrap(h - (v - e)))


@inline
def libm_eps32(y: float, x: float) -> np.float32:
    """float32(math.atan2(y, x))."""
    return np.float32(math.atan2(y, x))


@inline
def libm_bearing32(heading: float, y: float, x: float) -> np.float32:
    """float32(wrap(heading - math.atan2(y, x)))."""
    return np.float32(wrap(heading - math.atan2(y, x)))
