"""The best one-to-one assignment of pursuers to evaders by their capture times.

``best_assignment(times)`` takes the matrix of each pursuer's earliest capture time of each
evader (``times[i, j]``, inf where pursuer i cannot capture evader j) and returns the pairs
(pursuer, evader) that, in this order of priority:

1. capture as many evaders as can be captured, one pursuer per evader;
2. capture the last of them as early as possible (a bottleneck assignment: the game ends
   with its last capture);
3. take the least total time among those (ties of the last capture are common: times are
   whole steps).

Each step is an assignment problem (``scipy.optimize.linear_sum_assignment``) on a cost
matrix of 0/1 or times, so the answer is exact for any number of cars, rectangular
matrices included. One pursuer takes one evader: with fewer pursuers than evaders the rest
are left unassigned. ``baselines.team`` also plans routes of two evaders in turn, and uses
this assignment where there are too many cars to search them.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

Pairs = list[tuple[int, int]]


def _most_pairs(allowed: np.ndarray) -> int:
    """The largest number of (pursuer, evader) pairs, one each, among ``allowed`` ones."""
    rows, cols = linear_sum_assignment(np.where(allowed, 0.0, 1.0))
    return int(allowed[rows, cols].sum())


def best_assignment(times: np.ndarray) -> Pairs:
    """The pairs (pursuer i, evader j) of the best assignment of ``times`` (pursuers x
    evaders, seconds or steps, inf: no capture), sorted by pursuer; the module's docstring
    gives the order of priority. An evader no pursuer can capture is left out."""
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 2:
        raise ValueError(f"times must be a (pursuers, evaders) matrix, got shape {times.shape}")
    if np.isnan(times).any() or (times < 0).any():
        raise ValueError("times must be >= 0 or inf (no capture), without NaN")
    finite = np.isfinite(times)
    if not finite.any():
        return []
    most = _most_pairs(finite)  # 1. as many captures as possible
    levels = np.unique(times[finite])
    lo, hi = 0, len(levels) - 1  # 2. the smallest last capture keeping them: a bisection
    while lo < hi:
        mid = (lo + hi) // 2
        if _most_pairs(finite & (times <= levels[mid])) == most:
            hi = mid
        else:
            lo = mid + 1
    allowed = finite & (times <= levels[lo])
    big = 1.0 + float(times[allowed].sum())  # 3. any disallowed pair costs more than all
    rows, cols = linear_sum_assignment(np.where(allowed, times, big))
    return sorted((int(i), int(j)) for i, j in zip(rows, cols, strict=True) if allowed[i, j])


def last_capture(times: np.ndarray, pairs: Pairs) -> float:
    """The game's time under ``pairs``: the last of their capture times (inf when an evader
    of ``times`` is left out, the pursuers not winning; 0 for no evader)."""
    times = np.asarray(times, dtype=np.float64)
    if len({j for _, j in pairs}) < times.shape[1]:
        return float("inf")
    return max((float(times[i, j]) for i, j in pairs), default=0.0)
