"""The actions' check: what a steering action may be, and the error that names its agent."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def check_action(agent: str, action: Any) -> float:
    """The steering of ``agent``'s ``action`` in [-1, 1]; a bad action raises ``ValueError``
    naming the agent (the parallel env's own check, for wrappers)."""
    return steering_value(agent, action)


def steering_value(name: str, a: Any) -> float:
    """The action ``a`` of ``name`` as a float in [-1, 1]; bad input raises ``ValueError``:
    anything but a real number of shape (1,) or () (strings, bytes, booleans and complex
    numbers included), NaN or infinite values."""
    try:
        arr = None if a is None or isinstance(a, str | bytes) else np.asarray(a)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.dtype.kind not in "fiu" or arr.size != 1 or arr.ndim > 1:
        raise ValueError(
            f"action for agent {name!r} must be a real steering value of shape (1,), got {a!r}"
        )
    v = float(arr.reshape(-1)[0])
    if not math.isfinite(v):
        raise ValueError(f"action for agent {name!r} is not finite: {v}")
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
