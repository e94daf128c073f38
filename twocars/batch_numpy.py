"""The batched step's arithmetic on whole numpy arrays: the reference ``twocars.fused``'s
compiled kernels follow, used where numba is not installed (``BatchGame(compiled=False)``).

Each function works on a ``twocars.batch.BatchGame``'s arrays: the move, the physics and
the observation's values with the rewards and boundary tests (``advance``), the observation
kernel (``kernel``: ``twocars.observation.relative`` with ``xp=ARRAY``) and its packing
into float32 (``pack``), the distances the rewards compare (``pair_distance``,
``target_distance``) and the restarted bodies' jumps (``jump``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from twocars import rules
from twocars.observation import ARRAY, index, relative, wrap_array
from twocars.rewards import evader_progress, reinforcement
from twocars.series import half_turn

if TYPE_CHECKING:
    from twocars.batch import BatchGame

_D, _TD = (int(k) for k in index("distance", "target_distance"))
_EPS, _X_REL, _Y_REL, _T_ANGLE = (int(k) for k in index("eps", "x_rel", "y_rel", "target_angle"))

ARCTAN2_ULPS = 8
"""How far numpy's ``arctan2`` may be from libm's, in ulps, with a margin: it is libm's on
most machines, and SIMD code within 4 ulps on AVX-512 ones (numpy's SVML loops)."""


def advance(
    game: BatchGame, steering: np.ndarray, playing: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """The step's arithmetic on whole arrays (the reference ``twocars.fused`` follows):
    the move, the physics, the observation's values, the step rewards and the boundary
    tests (flat indices of the cars outside and of the evaders on the target)."""
    cfg, (d0, t0) = game.config, game._before or (None, None)
    dt = cfg.dt
    w = game._max_turn * np.clip(steering, -1.0, 1.0)  # Eqs 19-20
    w *= playing  # cars out of the game stand still
    half = (0.5 * dt) * w
    cos_h, sin_h, sinc = half_turn(half, game._series)
    v = game._speed * sinc  # along the chord of the arc: exact for a constant steering
    v *= playing
    # the chord's heading (mid-arc) and the new heading, by angle addition (no np.cos)
    cos, sin = game._cos, game._sin
    cos_c = cos * cos_h - sin * sin_h
    sin_c = sin * cos_h + cos * sin_h
    rec = game._car_records  # the velocities go straight into pymunk's records
    vx = np.multiply(v, cos_c, out=rec[..., 0])
    vy = np.multiply(v, sin_c, out=rec[..., 1])
    if game._angles:
        rec[..., 2] = w
    if game._restarted.any():
        jump(game)
    game.grid.step(dt)  # the physics: one space.step for every arena
    # pymunk's kinematic integration, mirrored: p + v dt (angle + w dt)
    game._px += vx * dt
    game._py += vy * dt
    game.x = game._px - game._oxc
    game.y = game._py - game._oyc
    if game._angles:
        game._angle += rec[..., 2] * dt
        game.heading = game._angle.copy()
    else:  # the same operation, on numpy's own headings
        game.heading += w * dt
    game._cos = cos_c * cos_h - sin_c * sin_h
    game._sin = sin_c * cos_h + cos_c * sin_h
    game.turn = w
    values = kernel(game)  # after the move, before the contacts (only turn may change)
    # step rewards: Eqs 43-45 for pursuers, progress for evaders (the same opponents)
    # (computed for every car, kept for each side: whole arrays are cheaper than columns)
    d1, t1 = values[_D], None if cfg.target is None else values[_TD]
    change = d1 - d0
    pursuer = reinforcement(d1, change / dt, game._c, cfg.capture_radius, game._far, xp=np)
    evader = evader_progress(change, None if t1 is None else t1 - t0, cfg)
    rewards = np.where(playing, np.where(game._pursuer, pursuer, evader), 0.0)
    if cfg.step_reward_weight != 1.0:  # the terminal terms come after, unweighted
        rewards *= cfg.step_reward_weight
    on_target = rules.NO_CARS if cfg.target is None else evaders_on_target(game, playing)
    x0, y0, x1, y1 = game._bounds
    x, y = game.x, game.y
    outside = np.flatnonzero((x < x0) | (x > x1) | (y < y0) | (y > y1))
    return values, rewards, outside, on_target


def kernel(game: BatchGame, rows: Any = slice(None)) -> list[np.ndarray]:
    """The observation kernel's entries (float64, (arenas, cars) each) of ``rows``. The
    headings go in unwrapped (the kernel wraps every angle it returns)."""
    x, y, heading = game.x[rows], game.y[rows], game.heading[rows]
    cos, sin = game._cos[rows], game._sin[rows]

    def opp(values: np.ndarray) -> np.ndarray:
        return opponents(game, values, rows)

    values = list(relative(
        x, y, heading, game._speed[rows], game.turn[rows], opp(x), opp(y), opp(heading),
        game._opp_speed[rows], game.config.target, game._rate_max, game.config.car_radius,
        xp=ARRAY, trig=(cos, sin, opp(cos), opp(sin)), opponents=opp,
    ))  # fmt: skip
    libm_angles(values, x, y, heading, game.config.target)
    return values


def _near_edge(v: np.ndarray, error: Any) -> np.ndarray:
    """Where a value within ``error`` of ``v`` may round to another float32 (or sign)."""
    lo, hi = v - error, v + error
    return (lo.astype(np.float32) != hi.astype(np.float32)) | ((lo < 0.0) != (hi < 0.0))


def libm_angles(
    values: list[np.ndarray],
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    target: tuple[float, float] | None,
) -> None:
    """eps and the target's angle recomputed by libm's ``math.atan2`` where numpy's value
    lies within ``ARCTAN2_ULPS`` of a float32's rounding edge (rare): the float32
    observations are then the single env's and the compiled step's on every machine, also
    where numpy's ``arctan2`` is not libm's (``twocars.fused.arctan``)."""
    eps, x_rel, y_rel = values[_EPS], values[_X_REL], values[_Y_REL]
    for i in map(tuple, np.argwhere(_near_edge(eps, ARCTAN2_ULPS * np.spacing(np.abs(eps))))):
        eps[i] = math.atan2(-x_rel[i], y_rel[i])
    if target is None:
        return
    tx, ty = target
    t_angle = values[_T_ANGLE]  # atan2's error, up to its ulps of pi, and wrap's edge
    near = _near_edge(t_angle, ARCTAN2_ULPS * np.spacing(math.pi))
    for i in map(tuple, np.argwhere(near | (np.abs(t_angle) > math.pi - 1e-6))):
        t_angle[i] = wrap_array(heading[i] - math.atan2(ty - y[i], tx - x[i]))


def opponents(game: BatchGame, values: np.ndarray, rows: Any = slice(None)) -> np.ndarray:
    """Each car's opponent's entry of ``values`` (arenas ``rows``, cars), contiguous."""
    if game.n_cars == 2:  # the other column: two column copies (1.7x cheaper than a take)
        other = np.empty_like(values)
        other[:, 0], other[:, 1] = values[:, 1], values[:, 0]
        return other
    return np.take_along_axis(values, game.opponent[rows], 1)


def pair_distance(
    game: BatchGame, x: np.ndarray, y: np.ndarray, rows: Any = slice(None)
) -> np.ndarray:
    """Each car's distance to its current opponent, (arenas, cars), for the cars of arenas
    ``rows`` at ``x``, ``y``: the kernel's own norm, so that it matches its distances."""
    return ARRAY.hypot(opponents(game, x, rows) - x, opponents(game, y, rows) - y)


def target_distance(game: BatchGame, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """Each car's distance to the target (None without one)."""
    if game.config.target is None:
        return None
    tx, ty = game.config.target
    return ARRAY.hypot(tx - x, ty - y)  # the kernel's own norm


def evaders_on_target(game: BatchGame, playing: np.ndarray) -> np.ndarray:
    """Flat indices of the playing evaders on their target after this step: Chipmunk's
    circle-circle test (squared distance of the centres below the squared sum of the
    radii) on pymunk's positions."""
    dx = game._px - game._tx
    dy = game._py - game._ty
    return np.flatnonzero((dx * dx + dy * dy < game._reach2) & playing & ~game._pursuer)


def jump(game: BatchGame) -> None:
    """Move the bodies of the arenas restarted since the last step to their starts with
    this step's velocities (in pymunk's records): (start - body) / dt more, so that the
    step lands on start + move within ulps (no call into pymunk per body)."""
    rows = np.flatnonzero(game._restarted)
    game._restarted[rows] = False
    body = [game._px[rows], game._py[rows]] + ([game._angle[rows]] if game._angles else [])
    start = game._start[rows, :, : len(body)]
    game._car_records[rows] += (start - np.stack(body, axis=-1)) * (1.0 / game.config.dt)


def pack(values: list[np.ndarray]) -> np.ndarray:
    """The kernel's entries as observations (arenas, cars, SIZE), float32."""
    return np.stack(values, axis=-1, dtype=np.float32, casting="same_kind")
