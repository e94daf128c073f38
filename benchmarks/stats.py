"""Aggregates over seeds: mean and a 95% percentile-bootstrap interval (pure functions)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def mean(values: Sequence[float]) -> float:
    """Mean of the finite values (NaN when there are none)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def bootstrap_ci(
    values: Sequence[float], level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of the finite ``values``: resample them
    with replacement ``resamples`` times and take the (1-level)/2 and (1+level)/2 quantiles
    of the resampled means. One value gives (v, v); none gives (NaN, NaN)."""
    finite = np.array([v for v in values if math.isfinite(v)], dtype=np.float64)
    if len(finite) == 0:
        return (float("nan"), float("nan"))
    if len(finite) == 1:
        return (float(finite[0]), float(finite[0]))
    rng = np.random.default_rng(seed)
    means = finite[rng.integers(0, len(finite), size=(resamples, len(finite)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return (float(lo), float(hi))


def aggregate(values: Sequence[float]) -> dict[str, float]:
    """``{"mean", "ci_low", "ci_high", "n"}`` over seeds."""
    lo, hi = bootstrap_ci(values)
    return {
        "mean": mean(values),
        "ci_low": lo,
        "ci_high": hi,
        "n": sum(math.isfinite(v) for v in values),
    }
