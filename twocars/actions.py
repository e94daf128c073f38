"""The actions' check: what a steering action may be, and the error that names its agent."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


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


def check_action_keys(actions: dict[str, Any], agents: list[str], live: list[int]) -> None:
    """Every playing agent (``live``: indices into ``agents``) has an action; an action for a
    finished agent is checked and ignored (as PettingZoo's ``aec_to_parallel`` does); an
    unknown name raises ``ValueError``."""
    playing = [agents[i] for i in live]
    for name, action in actions.items():
        if name not in agents:
            raise ValueError(f"action for unknown agent {name!r}; agents are {agents}")
        if name not in playing and action is not None:
            steering_value(name, action)  # a bad value is an error even when ignored
    missing = [a for a in playing if a not in actions]
    if missing:
        raise ValueError(f"missing actions for agents {missing}")
