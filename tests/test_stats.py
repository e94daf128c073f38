"""The aggregation over seeds, against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.stats import aggregate, bootstrap_ci, mean


def test_mean_ignores_non_finite():
    assert mean([1.0, 2.0, float("nan"), 3.0]) == 2.0
    assert math.isnan(mean([]))


def test_bootstrap_degenerate_cases():
    assert bootstrap_ci([4.0]) == (4.0, 4.0)
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    lo, hi = bootstrap_ci([])
    assert math.isnan(lo) and math.isnan(hi)


def test_bootstrap_two_values_by_hand():
    # resampled means of [0, 1] take 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4
    lo, hi = bootstrap_ci([0.0, 1.0], resamples=20000)
    assert (lo, hi) == (0.0, 1.0)
    lo, hi = bootstrap_ci([0.0, 1.0], level=0.4, resamples=20000)
    assert lo == hi == 0.5


def test_bootstrap_is_seeded_and_brackets_the_mean():
    values = list(np.random.default_rng(1).normal(10, 2, 30))
    a, b = bootstrap_ci(values), bootstrap_ci(values)
    assert a == b and a[0] < np.mean(values) < a[1]
    # the interval is about mean +- 1.96 sd / sqrt(n)
    half = 1.96 * np.std(values) / math.sqrt(30)
    assert (a[1] - a[0]) / 2 == pytest.approx(half, rel=0.2)


def test_aggregate_counts_finite_values():
    out = aggregate([1.0, 3.0, float("nan")])
    assert out["mean"] == 2.0 and out["n"] == 2
