"""The aggregation over seeds: BCa intervals against known cases and the undefined ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.stats import aggregate, bootstrap_ci, mean


def test_mean_ignores_non_finite():
    assert mean([1.0, 2.0, float("nan"), 3.0]) == 2.0
    assert math.isnan(mean([]))


@pytest.mark.parametrize("values", [[4.0], [2.0, 2.0, 2.0], [], [float("nan"), 1.0]])
def test_bca_is_undefined_for_one_value_or_all_equal(values):
    lo, hi = bootstrap_ci(values)
    assert math.isnan(lo) and math.isnan(hi)


def test_bca_two_values_span_them():
    # resampled means of [0, 1] are 0, 0.5, 1: the 95% interval is the whole range
    assert bootstrap_ci([0.0, 1.0]) == (0.0, 1.0)


def test_bca_matches_the_normal_interval_on_a_large_symmetric_sample():
    values = list(np.random.default_rng(1).normal(10, 2, 200))
    a, b = bootstrap_ci(values), bootstrap_ci(values)
    assert a == b and a[0] < np.mean(values) < a[1]  # seeded
    half = 1.96 * np.std(values, ddof=1) / math.sqrt(200)
    assert a[0] == pytest.approx(np.mean(values) - half, abs=0.05 * half + 0.02)
    assert a[1] == pytest.approx(np.mean(values) + half, abs=0.05 * half + 0.02)


def test_bca_corrects_for_skew():
    # a right-skewed sample: BCa shifts the interval right of the percentile one
    values = np.random.default_rng(3).exponential(1.0, 40)
    rng = np.random.default_rng(0)
    means = values[rng.integers(0, 40, (20000, 40))].mean(axis=1)
    p_lo, p_hi = np.quantile(means, [0.025, 0.975])
    lo, hi = bootstrap_ci(list(values))
    assert lo > p_lo and hi > p_hi


def test_aggregate_keeps_the_per_seed_values():
    out = aggregate([1.0, 3.0, float("nan")])
    assert out["mean"] == 2.0 and out["n"] == 2
    assert out["values"][:2] == [1.0, 3.0] and math.isnan(out["values"][2])
    assert out["ci_low"] <= 2.0 <= out["ci_high"]
