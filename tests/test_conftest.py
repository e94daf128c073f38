"""The shared helpers: ``assert_same`` sees one ulp, which an array's ``repr`` does not."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_same, difference, same


def _step(x: float) -> tuple:
    """A value shaped like a parallel env's step: dicts of arrays, floats, infos."""
    obs = {"pursuer_0": np.array([1.0, x, 3.0], dtype=np.float32)}
    info = {"pursuer_0": {"pose": (x, 2.0, 0.5), "time": x, "outcome": 0}}
    return obs, {"pursuer_0": x}, {"pursuer_0": False}, {"pursuer_0": False}, info


def test_one_ulp_is_a_difference():
    x = 0.1
    up = float(np.nextafter(x, 1.0))
    assert repr(np.array([x])) == repr(np.array([up]))  # numpy prints 8 digits
    assert_same(_step(x), _step(x))
    assert not same(_step(x), _step(up))  # the float, the tuple's float, the array's entry
    assert not same(x, up)
    assert not same([{"a": (x,)}], [{"a": (up,)}])
    for dtype in (np.float32, np.float64):
        a = np.full((2, 3), x, dtype=dtype)
        b = a.copy()
        b[1, 2] = np.nextafter(b[1, 2], dtype(1.0))
        assert difference(a, b) == f"the value[1, 2]: {a[1, 2]!r} vs {b[1, 2]!r}"
        assert not same(dtype(x), np.nextafter(dtype(x), dtype(1.0)))
    with pytest.raises(AssertionError, match=r"\[1\]\['pursuer_0'\]"):
        assert_same(_step(x), _step(up))


def test_nan_is_nan_and_types_shapes_keys_count():
    nan = float("nan")
    assert same(nan, nan) and same(np.float32(nan), np.float32(nan))
    assert same(np.array([1.0, nan]), np.array([1.0, nan]))
    assert not same(np.array([1.0, nan]), np.array([nan, 1.0]))
    assert not same(np.zeros(2), np.zeros(2, dtype=np.float32))
    assert not same(np.zeros(2), np.zeros((1, 2)))
    assert not same(np.float32(1.0), 1.0)
    assert not same((1, 2), [1, 2])
    assert not same({"a": 1, "b": 2}, {"b": 2, "a": 1})
    assert not same([1, 2], [1, 2, 3])
    assert same(np.array([True, False]), np.array([True, False]))
    assert not same(np.array([1, 2]), np.array([1, 3]))
