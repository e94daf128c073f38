"""Zero-order Takagi-Sugeno fuzzy systems (Section 3): triangular sets, product t-norm,
singleton fuzzifier, centre-average defuzzifier (Eq. 8)::

    u(x) = sum_l phi_l(x) chi_l,    phi_l(x) = prod_i mu_il(x_i) / sum_m prod_i mu_im(x_i)

The normalised firing strengths phi are also the gradients du/dchi and dV/dzeta of Eqs 16
and 18. Evaluated for one input or a batch with numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

LABELS = ("NB", "NS", "ZE", "PS", "PB")


@dataclass(frozen=True)
class Triangle:
    """A triangular set with feet ``a``, ``c`` and peak ``b`` (a <= b <= c). With
    ``left_shoulder`` (``right_shoulder``) it stays 1 left of b (right of b)."""

    a: float
    b: float
    c: float
    left_shoulder: bool = False
    right_shoulder: bool = False

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"triangle {name} must be finite, got {getattr(self, name)}")
        if not self.a <= self.b <= self.c:
            raise ValueError(f"triangle needs a <= b <= c, got a={self.a}, b={self.b}, c={self.c}")
        if self.a == self.c:
            raise ValueError(f"triangle has zero width at {self.a}")

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            rise = np.where(self.b > self.a, (x - self.a) / (self.b - self.a), 1.0)
            fall = np.where(self.c > self.b, (self.c - x) / (self.c - self.b), 1.0)
        rise = np.where(x >= self.b, 1.0, rise)
        fall = np.where(x <= self.b, 1.0, fall)
        if self.left_shoulder:
            rise = np.ones_like(x)
        if self.right_shoulder:
            fall = np.ones_like(x)
        return np.clip(np.minimum(rise, fall), 0.0, 1.0)


@dataclass(frozen=True)
class Partition:
    """Sets over one input: ``n`` triangles with evenly spaced peaks over [low, high], each
    foot on its neighbours' peaks, the outer two saturating beyond the span (shoulders).
    Memberships sum to 1 everywhere (a Ruspini partition)."""

    low: float
    high: float
    n: int = 5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.high <= self.low:
            raise ValueError(
                f"partition span must be finite with low < high, got {self.low}, {self.high}"
            )
        if self.n < 2:
            raise ValueError(f"a partition needs at least 2 sets, got {self.n}")

    @property
    def centres(self) -> np.ndarray:
        return np.linspace(self.low, self.high, self.n)

    def sets(self) -> list[Triangle]:
        c, step = self.centres, (self.high - self.low) / (self.n - 1)
        return [
            Triangle(c[i] - step, c[i], c[i] + step, i == 0, i == self.n - 1) for i in range(self.n)
        ]

    def memberships(self, x: np.ndarray | float) -> np.ndarray:
        """(..., n) memberships of x in each set."""
        x = np.asarray(x, dtype=np.float64)
        return np.stack([s(x) for s in self.sets()], axis=-1)

    def locate(self, x: float) -> tuple[int, float]:
        """Fast scalar path: (k, w) such that set k has membership 1 - w and set k + 1 has
        w (the only two non-zero ones); equal to ``memberships`` (tested)."""
        step = (self.high - self.low) / (self.n - 1)
        t = (x - self.low) / step
        if t <= 0.0:
            return 0, 0.0
        if t >= self.n - 1:
            return self.n - 2, 1.0
        k = int(t)
        return k, t - k

    def locate_many(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``locate`` for an array of inputs: (k, w) arrays (equal to it, tested)."""
        t = (np.asarray(x, dtype=np.float64) - self.low) / ((self.high - self.low) / (self.n - 1))
        k = np.clip(np.floor(t), 0, self.n - 2)
        return k.astype(np.int64), np.clip(t - k, 0.0, 1.0)


class FuzzySystem:
    """A zero-order TSK system over the product of input partitions, one consequent per rule
    (rules in row-major order: the first input's set is the row)."""

    def __init__(self, partitions: Sequence[Partition], consequents: np.ndarray | None = None):
        self.partitions = tuple(partitions)
        self.shape = tuple(p.n for p in self.partitions)
        self.n_rules = int(np.prod(self.shape))
        if consequents is None:
            consequents = np.zeros(self.shape)
        consequents = np.asarray(consequents, dtype=np.float64)
        if consequents.shape != self.shape:
            raise ValueError(f"consequents must have shape {self.shape}, got {consequents.shape}")
        self.consequents = consequents.copy()

    def strengths(self, x: np.ndarray) -> np.ndarray:
        """Normalised firing strengths phi (Eq. 8), shape (..., n_rules) for x (..., n_inputs)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1] != len(self.partitions):
            raise ValueError(f"expected {len(self.partitions)} inputs, got shape {x.shape}")
        w = np.ones((*x.shape[:-1], 1))
        for i, part in enumerate(self.partitions):  # product t-norm over the inputs
            mu = part.memberships(x[..., i])
            w = (w[..., :, None] * mu[..., None, :]).reshape(*x.shape[:-1], -1)
        total = w.sum(axis=-1, keepdims=True)
        return w / np.where(total > 0, total, 1.0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Centre-average output (Eq. 8) for x (..., n_inputs)."""
        return self.strengths(x) @ self.consequents.reshape(-1)

    def surface(self, n: int = 41, spans: Sequence[tuple[float, float]] | None = None):
        """The output on an n x n grid over two inputs: (grid_0, grid_1, values[i0, i1])."""
        if len(self.partitions) != 2:
            raise ValueError("a control surface needs exactly two inputs")
        spans = spans or [(p.low * 1.5, p.high * 1.5) for p in self.partitions]
        g0, g1 = (np.linspace(lo, hi, n) for lo, hi in spans)
        xx = np.stack(np.meshgrid(g0, g1, indexing="ij"), axis=-1)
        return g0, g1, self(xx)
