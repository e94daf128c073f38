"""Half turns' cosines and sines as Taylor series: the batched arenas' trigonometry.

The default game's half turns per step are at most 0.0103 rad; their series, cut where the
omitted terms fall under 2**-60 of 1, need 4 terms and cost a tenth of np.cos and np.sin
(measured at 4096 arenas). Above ``SERIES`` rad numpy's own functions are used.
"""

from __future__ import annotations

import math

import numpy as np

SERIES = 0.1  # rad: half turns up to this use the Taylor series of half_turn
NEGLIGIBLE = 2.0**-60  # a series term below this (of 1) is dropped: far under half an ulp


def series(bound: float) -> tuple[list[float], list[float]] | None:
    """The Taylor coefficients of sin(h)/h and cos(h) in h**2 (1/(2k+1)!, 1/(2k)!, signs
    alternating) for half turns |h| <= ``bound``, up to the last term that can exceed
    ``NEGLIGIBLE``; None above ``SERIES`` (np.cos and np.sin then)."""
    if bound > SERIES:
        return None
    sinc, cos = [1.0], [1.0]
    for k in range(1, 12):
        power = bound ** (2 * k)
        if power / math.factorial(2 * k) < NEGLIGIBLE:
            break
        cos.append(1.0 / math.factorial(2 * k))
        if power / math.factorial(2 * k + 1) >= NEGLIGIBLE:
            sinc.append(1.0 / math.factorial(2 * k + 1))
    return sinc, cos


def horner(h2: np.ndarray, coefficients: list[float]) -> np.ndarray:
    """sum_k (-1)**k coefficients[k] * h2**k."""
    if len(coefficients) == 1:
        return np.full_like(h2, coefficients[0])
    acc = coefficients[-1] * h2
    for a in coefficients[-2:0:-1]:
        acc = (a - acc) * h2
    return coefficients[0] - acc


def half_turn(
    half: np.ndarray, series: tuple[list[float], list[float]] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cos(h), sin(h) and sin(h)/h (1 at 0) of the half turns h: with ``series``
    (``series``) as Taylor series whose omitted terms are under 2**-60 of 1, 10x cheaper
    than np.cos and np.sin (the default game's half turns, <= 0.0103 rad, need 4 terms)."""
    if series is None:
        cos, sin = np.cos(half), np.sin(half)
        safe = np.where(half == 0.0, 1.0, half)
        return cos, sin, np.where(half == 0.0, 1.0, sin / safe)
    h2 = half * half
    sinc = horner(h2, series[0])
    return horner(h2, series[1]), half * sinc, sinc
