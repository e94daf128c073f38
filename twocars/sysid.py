"""System identification of a robot car (Section 6): first-order difference equations fitted
by least squares, validated open loop, turned into a config's car parameters.

Model (Eqs 38-39), for the forward speed v (command u) and the turn rate w (command delta)::

    v[k] = a_v v[k-1] + b_v u[k]          w[k] = a_w w[k-1] + b_w delta[k]

with the differential drive of Eqs 36-37: u_R = u - delta, u_L = u + delta. Steady states
for a unit command: V = b_v / (1 - a_v), V / R = b_w / (1 - a_w) (Section 7).

Log format (CSV, one row per sampling step k, header required)::

    t,u,delta,v,w
    0.09,1.0,0.5,4.93,0.049

``t`` the time at the end of step k (s), ``u`` and ``delta`` the commands applied during
step k, ``v`` (px/s) and ``w`` (rad/s) the speed and turn rate measured over step k. Rows
with ``t`` decreasing start a new run (the previous sample does not carry over).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from twocars.io import write_bytes_atomic

COLUMNS = ("t", "u", "delta", "v", "w")


def differential_drive(u: Any, delta: Any) -> tuple[Any, Any]:
    """Wheel commands (u_R, u_L) = (u - delta, u + delta) (Eqs 36-37)."""
    return u - delta, u + delta


def from_wheels(u_right: Any, u_left: Any) -> tuple[Any, Any]:
    """The inverse of ``differential_drive``: (u, delta)."""
    return (u_right + u_left) / 2, (u_left - u_right) / 2


@dataclass(frozen=True)
class FirstOrder:
    """y[k] = a y[k-1] + b u[k]."""

    a: float
    b: float

    @property
    def steady_state(self) -> float:
        """The output for a unit command held forever."""
        return self.b / (1.0 - self.a)

    def simulate(self, u: np.ndarray, y0: float = 0.0) -> np.ndarray:
        """Open loop from its own predictions (Eq. 40): y[k] for each u[k]."""
        y, out = y0, np.empty(len(u))
        for k, uk in enumerate(u):
            y = self.a * y + self.b * uk
            out[k] = y
        return out


def fit_first_order(
    y: np.ndarray, u: np.ndarray, runs: np.ndarray | None = None, method: str = "ls"
) -> FirstOrder:
    """(a, b) in y[k] = a y[k-1] + b u[k] (Eqs 38-39). ``runs`` labels each sample's run:
    pairs across runs are not used.

    ``method="ls"``: ordinary least squares, as in the paper; exact on clean data, but
    measurement noise on y (rates differentiated from camera poses are noisy and correlated
    from one sample to the next) biases it. ``method="iv"``: instrumental-variable least
    squares with u[k-1] as the instrument of y[k-1], consistent under such noise."""
    y, u = np.asarray(y, dtype=np.float64), np.asarray(u, dtype=np.float64)
    if y.shape != u.shape or y.ndim != 1 or len(y) < 4:
        raise ValueError(
            f"y and u must be 1-D of the same length >= 4, got {y.shape} and {u.shape}"
        )
    if method not in ("ls", "iv"):
        raise ValueError(f"method must be 'ls' or 'iv', got {method!r}")
    runs = np.zeros(len(y)) if runs is None else np.asarray(runs)
    k = np.arange(2, len(y)) if method == "iv" else np.arange(1, len(y))
    k = k[runs[k] == runs[k - (2 if method == "iv" else 1)]]
    regressors = np.stack([y[k - 1], u[k]], axis=1)
    if len(k) < 2 or np.linalg.matrix_rank(regressors) < 2:
        raise ValueError("the log does not excite the model: vary the command")
    if method == "ls":
        (a, b), *_ = np.linalg.lstsq(regressors, y[k], rcond=None)
    else:
        instruments = np.stack([u[k - 1], u[k]], axis=1)
        moments = instruments.T @ regressors
        if abs(np.linalg.det(moments)) < 1e-12 * max(1.0, float(np.abs(moments).max()) ** 2):
            raise ValueError("the command does not vary: no instrument; use method='ls'")
        (a, b) = np.linalg.solve(moments, instruments.T @ y[k])
    return FirstOrder(float(a), float(b))


@dataclass(frozen=True)
class Identification:
    speed: FirstOrder
    turn: FirstOrder

    def car_parameters(self, role: str = "pursuer") -> dict[str, float]:
        """Config overrides for that car: its speed and maximum turn rate."""
        if role not in ("pursuer", "evader"):
            raise ValueError(f"role must be 'pursuer' or 'evader', got {role!r}")
        return {
            f"{role}_speed": self.speed.steady_state,
            f"{role}_turn_rate": self.turn.steady_state,
        }


def identify(log: dict[str, np.ndarray], turn_method: str = "ls") -> Identification:
    """Fit speed and turn-rate models to a log (``read_log``'s columns). The speed model is
    fitted by least squares (its command is usually constant: the transient from rest
    identifies it, and a constant command is no instrument); the turn model by
    ``turn_method``."""
    runs = np.concatenate([[0], np.cumsum(np.diff(log["t"]) <= 0)])
    return Identification(
        fit_first_order(log["v"], log["u"], runs, "ls"),
        fit_first_order(log["w"], log["delta"], runs, turn_method),
    )


def read_log(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a CSV log; a missing column or a non-number is a ``ValueError`` naming it."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing columns {missing}; a log has {list(COLUMNS)}")
        rows = list(reader)
    for k, row in enumerate(rows, start=2):  # line 1 is the header
        short = [c for c in COLUMNS if row.get(c) is None]
        if short:
            raise ValueError(f"{path}: line {k} is short: no value for columns {short}")
    out = {}
    for c in COLUMNS:
        try:
            out[c] = np.array([float(r[c]) for r in rows])
        except ValueError as err:
            raise ValueError(f"{path}: column {c!r} holds a non-number: {err}") from None
        if not np.all(np.isfinite(out[c])):
            raise ValueError(f"{path}: column {c!r} holds a non-finite value")
    return out


def write_log(path: str | os.PathLike[str], log: dict[str, np.ndarray]) -> None:
    lines = [",".join(COLUMNS)]
    lines += [",".join(f"{log[c][k]:.9g}" for c in COLUMNS) for k in range(len(log["t"]))]
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode())


def log_from_simulation(
    config: Any, steering: np.ndarray, seed: int = 0, role: str = "pursuer"
) -> dict[str, np.ndarray]:
    """A log of one car of the simulator (with the config's lag and camera noise): each row
    of ``steering`` is one run from rest; v and w are measured from the noisy poses."""
    import twocars

    env = twocars.parallel_env(config=config.replace(target=None, arena=(0.0, 0.0, 1e5, 1e5)))
    car = f"{role}_0"
    other = "evader_0" if role == "pursuer" else "pursuer_0"
    rng = np.random.default_rng(seed)
    cols: dict[str, list[float]] = {c: [] for c in COLUMNS}
    noise_xy, noise_h = config.position_noise, config.heading_noise
    for run in np.atleast_2d(steering):
        env.reset(
            seed=int(rng.integers(2**31)),
            options={"initial_state": {car: (5e4, 5e4, 0.0), other: (9e4, 9e4, 0.0)}},
        )
        pose = np.array(env._arena.pose(0 if role == "pursuer" else 1))
        seen = pose + rng.normal(0, [noise_xy, noise_xy, noise_h])
        t = 0.0
        for delta in run:
            t0 = env._arena.time
            _, _, _, _, infos = env.step(
                {car: np.array([delta], np.float32), other: np.zeros(1, np.float32)}
            )
            dt = env._arena.time - t0
            now = np.array(infos[car]["pose"]) + rng.normal(0, [noise_xy, noise_xy, noise_h])
            t += dt
            cols["t"].append(t)
            cols["u"].append(1.0)
            cols["delta"].append(float(delta))
            cols["v"].append(math.hypot(now[0] - seen[0], now[1] - seen[1]) / dt)
            cols["w"].append((now[2] - seen[2]) / dt)
            seen = now
    return {c: np.array(v) for c, v in cols.items()}
