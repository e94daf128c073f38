"""The kernels' shared pieces: numba's decorators and the numbers as numpy computes them
(the Taylor series of the half turns, angle wrapping, clipping) and the game's constants."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from twocars.observation import TAU

numba: Any
try:  # numba is optional: numpy is the fallback
    import numba
except ImportError:  # pragma: no cover - exercised by the CI job without numba
    numba = None

AVAILABLE = numba is not None
"""numba is installed."""
ENABLED = AVAILABLE and os.environ.get("TWOCARS_NUMBA", "1") != "0"
"""``BatchGame`` uses these kernels by default (numba installed, ``TWOCARS_NUMBA`` not 0)."""

_INV_TAU = 1.0 / TAU


def _cache_dir() -> str | None:
    """numba's cache for these kernels, in a folder named by their sources' hash: numba
    checks a cached function against its own file only, so a kernel whose inlined parts
    changed in another file would load stale code (seen); the files of the numbers they
    take as compile-time constants (the outcomes' codes, TAU) count too. None (numba's own place) when
    the user set ``NUMBA_CACHE_DIR`` or the folder cannot be written."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    here = Path(__file__).parent  # and the numbers they take as constants
    sources = [
        *sorted(here.glob("*.py")),
        here.parent / "outcomes.py",
        here.parent / "observation.py",
    ]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(home) / "twocars" / "numba" / digest
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return None
    return str(folder)


_CACHE = _cache_dir() if numba is not None else None


def _njit(function: Any, **options: Any) -> Any:
    if numba is None:
        return function  # plain Python (very slow): BatchGame does not use it without numba
    saved = numba.config.CACHE_DIR
    if _CACHE is not None:  # numba picks the cache's folder here, at decoration
        numba.config.CACHE_DIR = _CACHE
    try:
        return numba.njit(nogil=True, cache=True, error_model="numpy", **options)(function)
    finally:
        numba.config.CACHE_DIR = saved


def jit(function: Any) -> Any:
    """A kernel: compiled, cached, without the GIL, numpy's floating-point errors (inf and
    NaN, no exceptions)."""
    return _njit(function)


def inline(function: Any) -> Any:
    """A kernel's part, inlined where it is called (numba's own inlining: a call per arena
    with a dozen arrays costs more than the arena's arithmetic, measured)."""
    return _njit(function, inline="always")


TERMS = 6
"""The series' length here: ``twocars.series`` keeps at most 6 terms for half turns up to
``SERIES``; shorter ones are padded with zeros at the top, which gives the same numbers
(the leading products are exact zeros)."""

CONSTANTS = (
    "tx", "ty", "rate_max", "min_distance", "dt", "closing", "near", "far", "away_scale",
    "target_scale", "weight", "x0", "y0", "x1", "y1", "reach2",
)  # fmt: skip
"""The game's numbers the kernels take, in this order (``constants``)."""


def coefficients(terms: list[float]) -> np.ndarray:
    """A series' coefficients (``twocars.series.series``) padded to ``TERMS``."""
    if len(terms) > TERMS:
        raise ValueError(f"a series of {len(terms)} terms; the kernels take up to {TERMS}")
    return np.array(terms + [0.0] * (TERMS - len(terms)))


def constants(config: Any, rate_max: float, closing: float, far: float) -> np.ndarray:
    """``CONSTANTS`` of a game: the target (0, 0 without one), the observation's clip and
    minimum distance, the rewards' scales (``twocars.rewards``), the arena and the squared
    reach of a car to the target (Chipmunk's circle-circle test)."""
    tx, ty = config.target or (0.0, 0.0)
    dt, reach = config.dt, config.car_radius + config.target_radius
    return np.array([
        tx, ty, rate_max, config.car_radius, dt, closing, config.capture_radius, far,
        (config.pursuer_speed + config.evader_speed) * dt, config.evader_speed * dt,
        config.step_reward_weight, *config.arena, reach * reach,
    ])  # fmt: skip


# ---- numbers, as numpy computes them ----------------------------------------------------
@inline
def horner(h2: float, c: np.ndarray) -> float:
    """``twocars.series.horner`` for one number, in its order of operations."""
    acc = c[5] * h2
    acc = (c[4] - acc) * h2
    acc = (c[3] - acc) * h2
    acc = (c[2] - acc) * h2
    acc = (c[1] - acc) * h2
    return c[0] - acc


@inline
def wrap(angle: float) -> float:
    """``twocars.observation.wrap_array`` for one number."""
    return angle - TAU * np.floor(angle * _INV_TAU + 0.5)


@inline
def clip(v: float, lo: float, hi: float) -> float:
    v = v if v > lo else lo
    return v if v < hi else hi


@inline
def flat(array: np.ndarray) -> np.ndarray:
    return array.reshape(-1)  # one index per car: half the cost of [a, i] (measured)
