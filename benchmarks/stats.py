"""Aggregates over seeds: the mean and a 95% BCa bootstrap interval of it
(``scipy.stats.bootstrap``, bias-corrected and accelerated), pure functions.

The interval is over the run seeds: each seed's figure (itself a mean over the scenario's
evaluation starts) is one value. With fewer than two distinct values BCa is undefined (one
seed, or every seed giving the same figure, e.g. a fixed law against a fixed law): there is
no interval, only the value, and the report says so. With 3 seeds the bootstrap has only 10
distinct resampled means: an interval over 3 seeds is a rough guide, the ``full`` suite
(10 seeds) gives the headline figures."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

LEVEL = 0.95
"""The intervals' confidence level."""

METHOD = "BCa"
"""``scipy.stats.bootstrap``'s method: bias-corrected and accelerated percentile bootstrap."""


def mean(values: Sequence[float]) -> float:
    """Mean of the finite values (NaN when there are none)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def bootstrap_ci(
    values: Sequence[float], level: float = LEVEL, resamples: int = 9999, seed: int = 0
) -> tuple[float, float]:
    """The BCa bootstrap interval of the mean of the finite ``values`` (``scipy.stats.bootstrap``,
    ``resamples`` resamples drawn with ``seed``); (NaN, NaN) where it is undefined: fewer than
    two finite values, or all of them equal."""
    finite = np.array([v for v in values if math.isfinite(v)], dtype=np.float64)
    if len(finite) < 2 or np.all(finite == finite[0]):
        return (float("nan"), float("nan"))
    from scipy.stats import bootstrap

    with warnings.catch_warnings():  # a degenerate resampling distribution: NaN, handled below
        warnings.simplefilter("ignore")
        result = bootstrap(
            (finite,),
            np.mean,
            n_resamples=resamples,
            confidence_level=level,
            method=METHOD,
            rng=np.random.default_rng(seed),
        )
    lo, hi = float(result.confidence_interval.low), float(result.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return (float("nan"), float("nan"))
    return (lo, hi)


def aggregate(values: Sequence[float]) -> dict[str, Any]:
    """``{"mean", "ci_low", "ci_high", "n", "values"}`` over seeds: ``values`` are the
    per-seed figures as given (NaN: missing), ``n`` the finite ones, the interval NaN where
    BCa is undefined (see ``bootstrap_ci``)."""
    lo, hi = bootstrap_ci(values)
    return {
        "mean": mean(values),
        "ci_low": lo,
        "ci_high": hi,
        "n": sum(math.isfinite(v) for v in values),
        "values": [float(v) for v in values],
    }
