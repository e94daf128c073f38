"""Starting states: the paper's named test start and a seeded sampler.

The sampler draws starts meeting the paper's conditions (Section 7; PAPER_NOTES section 1):

1. every evader is closer to the target than every pursuer (skipped without a target);
2. every evader is in front of its nearest pursuer: its bearing in that pursuer's frame is
   within [-pi/2, pi/2];

and keeps every car ``start_margin`` inside the walls, ``start_min_distance`` away from every
car of the other side (and beyond ``capture_radius``: no game starts with a capture), and
every evader outside the target. Condition 3 (capturable under
optimal play) is the ``accept`` filter: any ``Callable[[GameConfig, dict], bool]``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from twocars import fused
from twocars.config import GameConfig

Pose = tuple[float, float, float]
Start = dict[str, Pose]
StartFilter = Callable[[GameConfig, Start], bool]

PAPER_TEST_START: Start = {
    "pursuer_0": (15.0, 30.0, math.radians(72.0)),
    "evader_0": (50.0, 110.0, 0.0),
}
"""Section 7's test start, never used in training: pursuer (15, 30) at 72 deg, evader
(50, 110) at 0 deg."""

NAMED_STARTS: dict[str, Start] = {"paper_test": PAPER_TEST_START}


def meets_conditions(config: GameConfig, start: Start) -> bool:
    """Conditions 1 and 2 of the paper and the sampler's geometric margins."""
    x0, y0, x1, y1 = config.arena
    m = config.start_margin
    pursuers = [start[f"pursuer_{i}"] for i in range(config.n_pursuers)]
    evaders = [start[f"evader_{i}"] for i in range(config.n_evaders)]
    for x, y, _ in pursuers + evaders:
        if not (x0 + m <= x <= x1 - m and y0 + m <= y <= y1 - m):
            return False
    target = config.target
    for ex, ey, _ in evaders:
        d, (px, py, pth) = min(
            ((math.hypot(ex - p[0], ey - p[1]), p) for p in pursuers), key=lambda dp: dp[0]
        )
        if d < config.start_min_distance or d <= config.capture_radius:
            return False  # too close, or captured before the first step
        if (ex - px) * math.cos(pth) + (ey - py) * math.sin(pth) < 0.0:
            return False  # condition 2: in front of its nearest pursuer (|bearing| <= pi/2)
        if target is not None:
            tx, ty = target
            d_e = math.hypot(tx - ex, ty - ey)
            if d_e <= config.car_radius + config.target_radius + m:
                return False
            if any(math.hypot(tx - p[0], ty - p[1]) <= d_e for p in pursuers):
                return False  # condition 1: the evader is closer to the target
    return True


HOPELESS = 1_000_000
"""Car poses drawn with no start found after which a sampler gives up: conditions 1-2 hold
for a share of draws that falls fast with the number of cars (measured: 0.22 for 1v1,
0.022 for 3v2, 3e-4 for 5v5, none in 200,000 draws for 8v8). The error then comes in well
under a second."""


def sample_start(
    config: GameConfig,
    rng: np.random.Generator,
    accept: StartFilter | None = None,
    max_tries: int = 100_000,
    batch: int = 16,
) -> Start:
    """Draw a start meeting conditions 1-2 and ``accept`` (condition 3), by rejection.

    Candidates (uniform positions inside the margins, uniform headings) are drawn ``batch``
    at a time and tried in order, so a seed always gives the same start. At most
    ``max_tries`` candidates, and ``HOPELESS`` car poses, are drawn.
    """
    max_tries = min(max_tries, max(batch, HOPELESS // len(config.agents)))
    x0, y0, x1, y1 = config.arena
    m = config.start_margin
    names = config.agents
    low = np.array([x0 + m, y0 + m, -math.pi])
    span = np.array([x1 - x0 - 2 * m, y1 - y0 - 2 * m, 2 * math.pi])
    for _ in range(0, max_tries, batch):
        draws = (low + span * rng.random((batch, len(names), 3))).tolist()
        for poses in draws:
            start = {n: (p[0], p[1], p[2]) for n, p in zip(names, poses, strict=True)}
            if meets_conditions(config, start) and (accept is None or accept(config, start)):
                return start
    raise _no_start(config, max_tries)


def _no_start(config: GameConfig, tries: int, found: int = 0) -> RuntimeError:
    met = "no start" if found == 0 else f"only {found} starts"
    return RuntimeError(
        f"{met} met the conditions in {tries} draws: the arena {config.arena} may be "
        f"too small for {config.n_pursuers} pursuers and {config.n_evaders} evaders with "
        f"start_margin={config.start_margin} and start_min_distance={config.start_min_distance} "
        "(conditions 1-2 hold for a share of random draws that falls fast with the number of "
        "cars); use fewer cars, smaller margins, or give the starts (initial_state)"
    )


def conditions_batch(config: GameConfig, poses: np.ndarray) -> np.ndarray:
    """``meets_conditions`` for many candidates at once: ``poses`` (k, cars, 3) in the order
    of ``config.agents``; returns a (k,) mask (equal to ``meets_conditions``, tested)."""
    x0, y0, x1, y1 = config.arena
    m, n_p = config.start_margin, config.n_pursuers
    x, y = poses[..., 0], poses[..., 1]
    ok = ((x >= x0 + m) & (x <= x1 - m) & (y >= y0 + m) & (y <= y1 - m)).all(axis=1)
    px, py, pth = x[:, :n_p], y[:, :n_p], poses[:, :n_p, 2]
    ex, ey = x[:, n_p:], y[:, n_p:]
    d = np.hypot(ex[:, :, None] - px[:, None, :], ey[:, :, None] - py[:, None, :])  # (k, e, p)
    near = d.argmin(axis=2)  # each evader's nearest pursuer (the first on ties, as min())
    take = np.take_along_axis
    d_near = take(d, near[..., None], 2)[..., 0]
    ok &= ((d_near >= config.start_min_distance) & (d_near > config.capture_radius)).all(axis=1)
    nx, ny, nth = take(px, near, 1), take(py, near, 1), take(pth, near, 1)
    ok &= ((ex - nx) * np.cos(nth) + (ey - ny) * np.sin(nth) >= 0.0).all(axis=1)  # condition 2
    if config.target is not None:
        tx, ty = config.target
        d_e = np.hypot(tx - ex, ty - ey)  # (k, e)
        ok &= (d_e > config.car_radius + config.target_radius + m).all(axis=1)
        d_p = np.hypot(tx - px, ty - py)  # (k, p)
        ok &= (d_p[:, None, :] > d_e[:, :, None]).all(axis=(1, 2))  # condition 1
    return ok


def _draw(config: GameConfig, rng: np.random.Generator, chunk: int) -> np.ndarray:
    """``chunk`` candidates drawn uniformly inside the margins; those meeting
    ``conditions_batch``, in order. Compiled where numba is (``twocars.fused.starts``: the
    same starts, 6x faster, measured), else numpy's."""
    x0, y0, x1, y1 = config.arena
    m = config.start_margin
    low = np.array([x0 + m, y0 + m, -math.pi])
    span = np.array([x1 - x0 - 2 * m, y1 - y0 - 2 * m, 2 * math.pi])
    r = rng.random((chunk, len(config.agents), 3))
    if not fused.ENABLED:
        draws = low + span * r
        return draws[conditions_batch(config, draws)]
    bounds = np.array([x0 + m, y0 + m, x1 - m, y1 - m])
    tx, ty = config.target or (0.0, 0.0)
    out = np.empty_like(r)
    found = fused.draw_starts(
        r, low, span, config.n_pursuers, bounds, config.start_min_distance,
        config.capture_radius, config.target is not None, tx, ty,
        config.car_radius + config.target_radius + m, out,
    )  # fmt: skip
    return out[:found]


def sample_poses(
    config: GameConfig, rng: np.random.Generator, n: int, max_tries: int = 1_000_000
) -> np.ndarray:
    """``n`` starts meeting conditions 1-2 as an array (n, cars, 3) of x, y, heading (in the
    order of ``config.agents``), drawn by rejection in bulk: for batched arenas' resets.
    Seeded, but another sequence than repeated ``sample_start`` calls."""
    cars = len(config.agents)
    largest = max(64, min(1 << 16, (1 << 20) // cars))  # candidates per draw
    found = [np.empty((0, cars, 3))]
    count, tries, chunk = 0, 0, min(largest, max(64, 4 * n))
    while count < n:
        # give up when out of draws, or when the share found so far cannot reach n in time
        if tries >= max_tries or (tries * cars >= HOPELESS and n * tries > max_tries * count):
            raise _no_start(config, tries, count)
        good = _draw(config, rng, chunk)
        found.append(good)
        count += len(good)
        tries += chunk
        rate = max(count / tries, 1e-4)  # size the next chunk to what is missing
        chunk = int(min(largest, max(64, 1.2 * (n - count) / rate)))
    return np.concatenate(found)[:n]


class StartPool:
    """Starts of ``sample_poses`` drawn ``size`` at a time and handed out in order.

    The bulk sampler's cost per call is mostly fixed (about 0.2 ms for 76 starts, 0.8 us a
    start in thousands, measured): resetting the few arenas that finish each step from a
    pool pays it once per ``size`` starts. Seeded like ``sample_poses``: the same generator
    gives the same starts in the same order, whatever the sizes taken."""

    def __init__(self, config: GameConfig, rng: np.random.Generator, size: int = 4096) -> None:
        if size < 1:
            raise ValueError(f"the pool size must be >= 1, got {size}")
        self.config, self.rng, self.size = config, rng, size
        self._poses = np.empty((0, len(config.agents), 3))
        self._next = 0

    def take(self, k: int) -> np.ndarray:
        """The next ``k`` starts, (k, cars, 3)."""
        while self._next + k > len(self._poses):  # refill, one draw of size at a time
            drawn = sample_poses(self.config, self.rng, self.size)
            self._poses = np.concatenate([self._poses[self._next :], drawn])
            self._next = 0
        out = self._poses[self._next : self._next + k].copy()
        self._next += k
        return out

    def take_starts(self, k: int) -> list[Start]:
        """The next ``k`` starts as ``{agent: (x, y, heading)}`` (the starts of ``take``)."""
        names = self.config.agents
        return [
            {
                a: (float(pose[i, 0]), float(pose[i, 1]), float(pose[i, 2]))
                for i, a in enumerate(names)
            }
            for pose in self.take(k)
        ]


def wrap_heading(heading: float) -> float:
    """A finite heading in [-pi, pi]: one outside is wrapped by the IEEE remainder of 2 pi
    (exact); one inside is kept bit for bit."""
    return heading if -math.pi <= heading <= math.pi else math.remainder(heading, 2 * math.pi)


def wrap_headings(heading: np.ndarray) -> np.ndarray:
    """``wrap_heading`` of every entry of a finite array (the same numbers)."""
    outside = np.abs(heading) > math.pi
    if not outside.any():
        return heading
    heading = heading.copy()
    heading[outside] = [math.remainder(h, 2 * math.pi) for h in heading[outside]]
    return heading


def validate_start(config: GameConfig, start: Mapping[str, object] | str) -> Start:
    """Check a user-given start (or a named one): every agent once, finite, inside the arena."""
    if isinstance(start, str):
        if start not in NAMED_STARTS:
            raise ValueError(f"unknown named start {start!r}; valid: {sorted(NAMED_STARTS)}")
        start = NAMED_STARTS[start]
    if not isinstance(start, Mapping):
        raise ValueError(f"initial_state must be a dict of agent -> (x, y, heading), got {start!r}")
    names = config.agents
    unknown = sorted(set(start) - set(names))
    missing = [n for n in names if n not in start]
    if unknown or missing:
        raise ValueError(
            f"initial_state must give every agent exactly: unknown {unknown}, missing {missing}; "
            f"agents are {names}"
        )
    x0, y0, x1, y1 = config.arena
    out: Start = {}
    for name in names:
        try:
            x, y, th = (float(v) for v in start[name])  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise ValueError(
                f"initial_state[{name!r}] must be (x, y, heading_rad), got {start[name]!r}"
            ) from None
        if not all(math.isfinite(v) for v in (x, y, th)):
            raise ValueError(f"initial_state[{name!r}] is not finite: {(x, y, th)}")
        th = wrap_heading(th)
        if not (x0 < x < x1 and y0 < y < y1):
            raise ValueError(
                f"initial_state[{name!r}] = {(x, y)} is outside the arena {config.arena}"
            )
        out[name] = (x, y, th)
    return out


def start_poses(config: GameConfig, starts: list[Start]) -> np.ndarray:
    """Starts (``{agent: (x, y, heading)}``) as a (k, cars, 3) array in agent order."""
    names = config.agents
    pose = np.array([[start[nm] for nm in names] for start in starts], dtype=np.float64)
    return pose.reshape(len(starts), len(names), 3)


def restart_rows(mask: object, n: int) -> np.ndarray:
    """The indices of the arenas a reset ``mask`` (bool, or 0/1, of shape (n,)) restarts."""
    mask = np.asarray(mask)
    binary = mask.dtype == bool or (mask.dtype.kind in "iu" and ((mask == 0) | (mask == 1)).all())
    if mask.shape != (n,) or not binary:
        raise ValueError(
            f"the reset mask must be a bool array of shape ({n},), got {mask.dtype} of shape "
            f"{mask.shape}"
        )
    return np.flatnonzero(mask.astype(bool))


def reset_request(
    config: GameConfig,
    n: int,
    starts: list[Start] | None = None,
    mask: object = None,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A batched reset's (poses, arena indices): the arenas of ``mask`` (default all) of
    ``n``, from ``starts`` (one per arena, each checked) or from the seeded bulk sampler
    (``sample_poses``, ``rng``)."""
    which = np.arange(n) if mask is None else restart_rows(mask, n)
    if starts is None:
        rng = rng if rng is not None else np.random.default_rng()
        return sample_poses(config, rng, len(which)), which
    if isinstance(starts, str | dict):
        raise ValueError(f"starts must be a list of starts, one per arena to reset, got {starts!r}")
    if len(starts) != len(which):
        raise ValueError(f"{len(which)} arenas to reset, {len(starts)} starts given")
    return start_poses(config, [validate_start(config, start) for start in starts]), which


def validate_poses(
    config: GameConfig, pose: object, which: object, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Restart poses for arenas ``which`` of ``n``, checked: (k,) distinct indices in [0, n)
    and (k, cars, 3) finite poses inside the arena; the headings wrapped as
    ``wrap_headings`` (the others kept bit for bit). Returns them as arrays."""
    rows = np.asarray(which, dtype=np.intp)
    poses = np.asarray(pose, dtype=np.float64)
    cars = len(config.agents)
    if rows.ndim != 1 or poses.shape != (len(rows), cars, 3):
        raise ValueError(
            f"reset_poses takes k arena indices and poses of shape (k, {cars}, 3), got "
            f"indices of shape {rows.shape} and poses of shape {poses.shape}"
        )
    if len(rows) == 0:
        return rows, poses
    if rows.min() < 0 or rows.max() >= n:
        raise ValueError(f"arena indices must be in [0, {n}), got {rows.min()}..{rows.max()}")
    if len(np.unique(rows)) != len(rows):
        raise ValueError(f"arena indices to reset must be distinct, got {rows.tolist()}")
    if not np.isfinite(poses).all():
        raise ValueError("reset poses must be finite")
    x, y = poses[..., 0], poses[..., 1]
    x0, y0, x1, y1 = config.arena
    inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
    if not inside.all():
        a, i = np.argwhere(~inside)[0]
        raise ValueError(
            f"reset pose of {config.agents[i]} in arena {rows[a]}, "
            f"{(float(x[a, i]), float(y[a, i]))}, is outside the arena {config.arena}"
        )
    given = poses[..., 2]
    heading = wrap_headings(given)
    if heading is not given:  # some headings were wrapped
        poses = poses.copy()
        poses[..., 2] = heading
    return rows, poses


def initial_state(options: Any) -> Any:
    """The ``initial_state`` of a ``reset(options=...)`` (None: drawn). Options must be a
    dict; unknown keys are warned about, not refused (the ecosystem's checkers pass some)."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a dict such as {{'initial_state': 'paper_test'}}, "
            f"got {options!r}"
        )
    options = dict(options or {})
    initial = options.pop("initial_state", None)
    if options:
        warnings.warn(
            f"ignoring unknown reset options {sorted(options)}; valid: ['initial_state']",
            stacklevel=3,
        )
    return initial
