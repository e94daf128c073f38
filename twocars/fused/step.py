"""A batched step compiled: the move before the physics, the pass after it (the mirrored
integration, the observation, the rewards and boundary tests), the restarts (the rules
after it: ``twocars.fused.rules``)."""

from __future__ import annotations

import math

import numpy as np

from twocars.fused.numbers import clip, flat, horner, jit
from twocars.fused.observe import observe


# ---- before the physics ------------------------------------------------------------------
@jit
def move(
    steering: np.ndarray, playing: np.ndarray, max_turn: np.ndarray, speed: np.ndarray,
    cos: np.ndarray, sin: np.ndarray, sinc_series: np.ndarray, cos_series: np.ndarray,
    dt: float, records: np.ndarray, turn: np.ndarray, restarted: np.ndarray,
    start: np.ndarray, body: np.ndarray, steps: np.ndarray,
) -> int:  # fmt: skip
    """Eqs 19-20 over one step: each car's turn rate (``max_turn``, ``speed``: per car of an
    arena) into ``turn``, and the chord of its arc (half turns by the Taylor series of
    ``twocars.series``) as its velocity in pymunk's ``records`` (and the turn rate, if they
    hold one). The bodies (``body``: x, y and angle, as pymunk has them) of the arenas
    ``restarted`` since the last step get (start - body) / dt more, to land on their
    ``start`` plus this step's move; ``restarted`` is cleared. Returns the flat index of
    the first steering that is not finite (then nothing is written), else -1."""
    n, c = turn.shape
    steering, playing = flat(steering), flat(playing)
    for k in range(n * c):
        if not np.isfinite(steering[k]):
            return k
    cos, sin, turn = flat(cos), flat(sin), flat(turn)
    width = records.shape[-1]
    records = records.reshape(-1, width)
    half_dt = 0.5 * dt
    for a in range(n):
        counted = False
        for i in range(c):
            k = a * c + i
            if playing[k] and not counted:
                steps[a] += 1
                counted = True
            on = 1.0 if playing[k] else 0.0
            w = max_turn[i] * clip(steering[k], -1.0, 1.0) * on  # Eqs 19-20
            half = half_dt * w
            h2 = half * half
            sinc = horner(h2, sinc_series)
            ch = horner(h2, cos_series)
            sh = half * sinc
            v = speed[i] * sinc * on  # along the chord: exact for a constant steering
            records[k, 0] = v * (cos[k] * ch - sin[k] * sh)  # the chord's heading (mid-arc)
            records[k, 1] = v * (sin[k] * ch + cos[k] * sh)
            if width == 3:
                records[k, 2] = w
            turn[k] = w
    inv_dt = 1.0 / dt
    for a in range(n):
        if restarted[a]:
            restarted[a] = False
            for i in range(c):
                for f in range(width):
                    records[a * c + i, f] += (start[a, i, f] - body[f, a, i]) * inv_dt
    return -1


# ---- after the physics -------------------------------------------------------------------
@jit
def _advance(
    records: np.ndarray, dt: float, sinc_series: np.ndarray, cos_series: np.ndarray,
    body: np.ndarray, offset: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
    cos: np.ndarray, sin: np.ndarray, turn: np.ndarray,
) -> None:  # fmt: skip
    """Every car after ``space.step``: pymunk's kinematic integration mirrored on ``body``
    (p + v dt; the angle too if the records hold the turn rates), the poses in the arenas'
    frames (``offset``: each car's arena's), the new headings and their cosines and sines
    by angle addition (the half turns again: cheaper than keeping them, measured)."""
    width = records.shape[-1]
    records = records.reshape(-1, width)
    px, py, angle, ox, oy = (
        flat(body[0]),
        flat(body[1]),
        flat(body[2]),
        flat(offset[0]),
        flat(offset[1]),
    )
    x, y, heading, cos, sin, turn = (
        flat(x),
        flat(y),
        flat(heading),
        flat(cos),
        flat(sin),
        flat(turn),
    )
    half_dt = 0.5 * dt
    for k in range(len(x)):
        px[k] += records[k, 0] * dt
        py[k] += records[k, 1] * dt
        x[k] = px[k] - ox[k]
        y[k] = py[k] - oy[k]
        w = turn[k]
        if width == 3:
            angle[k] += records[k, 2] * dt
            heading[k] = angle[k]
        else:
            heading[k] += w * dt
        half = half_dt * w
        h2 = half * half
        ch = horner(h2, cos_series)
        sh = half * horner(h2, sinc_series)
        co, si = cos[k], sin[k]
        cc = co * ch - si * sh  # the chord's heading, then the new one
        sc = si * ch + co * sh
        cos[k] = cc * ch - sc * sh
        sin[k] = sc * ch + cc * sh


@jit
def _score(
    d1: np.ndarray, d0: np.ndarray, t1: np.ndarray, t0: np.ndarray,
    has_target: bool, playing: np.ndarray, n_pursuers: int, k: np.ndarray, x: np.ndarray,
    y: np.ndarray, body: np.ndarray, offset: np.ndarray, rewards: np.ndarray,
    outside: np.ndarray, on_target: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """Every car's step reward (``twocars.rewards``: Eq. 45 for pursuers, the evader's
    progress for evaders, 0 for the cars out of the game, times the step weight) into ``rewards``; the flat indices of the cars whose centre is outside the
    arena into ``outside``, and of the playing evaders on the target (Chipmunk's
    circle-circle test on pymunk's positions) into ``on_target``; returns how many of each."""
    dt, closing, near, far = k[4], k[5], k[6], k[7]
    away_scale, target_scale, weight = k[8], k[9], k[10]
    x0, y0, x1, y1, reach2, tx, ty = k[11], k[12], k[13], k[14], k[15], k[0], k[1]
    n, c = d1.shape
    n_out = n_on = 0
    for a in range(n):
        for i in range(c):
            if not playing[a, i]:
                r = 0.0
            elif i < n_pursuers:
                mu_closing = clip((d1[a, i] - d0[a, i]) / dt / closing, 0.0, 1.0)
                mu_near = clip((far - d1[a, i]) / (far - near), 0.0, 1.0)
                r = mu_closing if mu_closing < mu_near else mu_near  # Eq. 45
            else:
                r = (d1[a, i] - d0[a, i]) / away_scale
                if has_target:
                    r = 0.5 * r - 0.5 * (t1[a, i] - t0[a, i]) / target_scale
            rewards[a, i] = r * weight if weight != 1.0 else r
            xi, yi = x[a, i], y[a, i]
            if xi < x0 or xi > x1 or yi < y0 or yi > y1:
                outside[n_out] = a * c + i
                n_out += 1
            if has_target and i >= n_pursuers and playing[a, i]:
                dx = body[0, a, i] - (offset[0, a, i] + tx)
                dy = body[1, a, i] - (offset[1, a, i] + ty)
                if dx * dx + dy * dy < reach2:
                    on_target[n_on] = a * c + i
                    n_on += 1
    return n_out, n_on


@jit
def after_physics(
    records: np.ndarray, sinc_series: np.ndarray, cos_series: np.ndarray, body: np.ndarray,
    offset: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray, cos: np.ndarray,
    sin: np.ndarray, turn: np.ndarray, speed: np.ndarray, opp_speed: np.ndarray,
    opponent: np.ndarray, has_target: bool, k: np.ndarray, obs: np.ndarray, d1: np.ndarray,
    t1: np.ndarray, bearings: np.ndarray, d0: np.ndarray, t0: np.ndarray,
    playing: np.ndarray, n_pursuers: int, rewards: np.ndarray, outside: np.ndarray,
    on_target: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """After ``space.step``: the cars advanced (``_advance``), observed (``observe``, into
    ``obs``, ``d1``, ``t1``) and scored (``_score``, against the distances before the step
    ``d0``, ``t0``). Returns how many cars are ``outside`` and ``on_target``. (Three passes
    in one call: numba's inlining of the three into one loop over the arenas made slower
    code, measured.)"""
    n = x.shape[0]
    _advance(records, k[4], sinc_series, cos_series, body, offset, x, y, heading, cos, sin, turn)
    observe(
        np.arange(n), x, y, heading, cos, sin, speed, opp_speed, turn, opponent, has_target, k,
        obs, d1, t1, bearings,
    )  # fmt: skip
    return _score(
        d1, d0, t1, t0, has_target, playing, n_pursuers, k, x, y, body, offset, rewards,
        outside, on_target,
    )  # fmt: skip


# ---- restarts ---------------------------------------------------------------------------
@jit
def poses_ok(which: np.ndarray, pose: np.ndarray, n: int, k: np.ndarray, seen: np.ndarray) -> bool:
    """Whether restarts of arenas ``which`` (of ``n``) at ``pose`` (len(which), cars, 3: x,
    y, heading in the arena's frame) need nothing more: every index in range and once
    (``seen``: a zeroed scratch mask of the arenas, left zeroed), every pose finite, inside
    the arena (``constants`` ``k``) and with its heading in [-pi, pi]. Else
    ``twocars.starts.validate_poses`` says why, or wraps the headings."""
    x0, y0, x1, y1 = k[11], k[12], k[13], k[14]  # the arena (CONSTANTS)
    ok = True
    m = 0
    for m in range(len(which)):
        a = which[m]
        if a < 0 or a >= n or seen[a]:
            ok = False
            break
        seen[a] = True
        for i in range(pose.shape[1]):
            px, py, h = pose[m, i, 0], pose[m, i, 1], pose[m, i, 2]
            if not (x0 < px < x1 and y0 < py < y1 and np.isfinite(h) and abs(h) <= math.pi):
                ok = False
        if not ok:
            break
    for j in range(m + 1 if len(which) else 0):  # the scratch mask zeroed again
        if 0 <= which[j] < n:
            seen[which[j]] = False
    return ok


@jit
def restart(
    which: np.ndarray, pose: np.ndarray, offset: np.ndarray,
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, start: np.ndarray, turn: np.ndarray,
    alive: np.ndarray, steps: np.ndarray, captures: np.ndarray, reached: np.ndarray,
    capture_point: np.ndarray, restarted: np.ndarray, seen: np.ndarray, k: np.ndarray,
    has_target: bool, d0: np.ndarray, t0: np.ndarray,
) -> bool:  # fmt: skip
    """Restart arenas ``which`` with the cars at ``pose`` (k, cars, 3: x, y, heading in the
    arena's frame): their state reset, their starts in the space's frame (``offset``: each
    arena's) kept for pymunk's bodies, which get there with the next step (``move``).
    Writes nothing unless ``poses_ok``: returns whether it did. The distances before the
    next step, to the opponent and the target, go into ``d0`` and ``t0`` (1v1 arenas: the
    opponent is the other car)."""
    n, c = x.shape
    if not poses_ok(which, pose, n, k, seen):
        return False
    for m in range(len(which)):
        a = which[m]
        for i in range(c):
            px, py, h = pose[m, i, 0], pose[m, i, 1], pose[m, i, 2]
            x[a, i], y[a, i], heading[a, i] = px, py, h
            start[a, i, 0] = px + offset[a, 0]
            start[a, i, 1] = py + offset[a, 1]
            start[a, i, 2] = h + 0.0
            turn[a, i] = 0.0
            alive[a, i] = True
        restarted[a] = True
        steps[a], captures[a], reached[a] = 0, 0, 0
        capture_point[a, 0] = capture_point[a, 1] = np.nan
        for i in range(c):
            dx, dy = x[a, 1 - i] - x[a, i], y[a, 1 - i] - y[a, i]
            d0[a, i] = math.sqrt(dx * dx + dy * dy)
            if has_target:
                tdx, tdy = k[0] - x[a, i], k[1] - y[a, i]
                t0[a, i] = math.sqrt(tdx * tdx + tdy * tdy)
    return True
