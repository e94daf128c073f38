"""Batched arenas: N independent games in one pymunk ``Space``, stepped as arrays.

The arenas lie side by side on a grid, far enough apart that nothing of one can touch
anything of another (and each car's shape filter touches only the other side and the
target), in a spatial hash whose cells each hold one arena. Every step, the cars'
velocities go in through ``pymunk.batch`` (one numpy buffer, no copy), pymunk moves the
kinematic bodies and finds the contacts, and the contacts come out through
``pymunk.batch.get_space_arbiters`` (collision persistence 1: the cached arbiters are
exactly the pairs touching after this step) -- no Python callback per contact.

The poses are mirrored in numpy: pymunk integrates a kinematic body as ``p + v dt`` and
``angle + w dt``, and ``BatchGame`` applies the same float operations to the same numbers,
so its arrays equal pymunk's bodies (``poses()`` reads them back; a test checks they agree
bit for bit) without a read per step.

The game is the single env's: the same Eqs 19-20 steering with exact arc integration, the
same observation kernel (``twocars.observation.relative`` with ``xp=ARRAY``) and rewards
(``twocars.rewards``), and the same order of events (capture, then the target, then the
walls). The walls are the one rule tested as arrays: a car leaves when its centre crosses
the arena's boundary, which is when its sensor disc would touch the single arena's wall
segments (offset outward by the car radius). A test checks that batched games reproduce the
single env's observations, rewards, terminations and outcomes.

Cars whose game is over stand still (velocity 0) and their contacts are ignored until the
arena is reset. ``BatchGame.step`` does not reset by itself; ``reset(mask=...)`` restarts
chosen arenas (the vector env resets finished ones at the next step: Gymnasium's
"next-step" autoreset).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb

from twocars.arena import EVADER, PURSUER, TARGET, _chipmunk, _sensor
from twocars.config import GameConfig
from twocars.observation import ARRAY, SIZE, rate_bound, relative, wrap_array
from twocars.rewards import closing_speed, evader_progress, reinforcement, reinforcement_far
from twocars.starts import Start, sample_poses

CAPTURED, REACHED, LEFT, TIME_OUT, OPPONENTS_OUT = 1, 2, 3, 4, 5
OUTCOMES = {0: None, CAPTURED: "captured", REACHED: "reached_target", LEFT: "left_arena",
            TIME_OUT: "time_out", OPPONENTS_OUT: "opponents_out"}  # fmt: skip
_VEL = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY  # record: vx, vy, w
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE  # record: angle, x, y
_PAIRS = pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID
_set_position = pymunk.Body.position.fset  # without pymunk's cffi module: the properties
_set_angle = pymunk.Body.angle.fset


_SERIES = 0.1  # rad: half turns up to this use the Taylor series below


def _sinc_half(half: np.ndarray, series: bool) -> np.ndarray:
    """sin(h)/h (1 at 0): the chord's length over the arc's. With ``series`` (all |h| <=
    _SERIES) a Taylor series, exact to the last bit (the next term is < 3e-18) and 10x
    cheaper than np.sin."""
    if not series:
        safe = np.where(half == 0.0, 1.0, half)
        return np.where(half == 0.0, 1.0, np.sin(safe) / safe)
    h2 = half * half
    return 1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0 * (1.0 - h2 / 72.0)))


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to keep freed memory instead of returning it to the system.

    A step of 4096 arenas makes about a hundred temporary arrays of 64 KB (and a few of
    0.5 MB); with glibc's defaults (trim above 128 KB of free heap, mmap from 128 KB) most of
    them page-fault afresh, which costs more than their arithmetic (2.5x on the observation
    kernel, measured). This raises the trim threshold to 256 MB and fixes the mmap threshold
    at 32 MB for the process: it keeps up to that much freed memory for reuse. ``BatchGame``
    calls it unless ``BatchGame.tune_malloc`` is False; elsewhere than glibc it does nothing.
    Returns whether it applied.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # glibc's malloc.h
    _MALLOC_TUNED = bool(mallopt(m_trim_threshold, 256 << 20)) and bool(
        mallopt(m_mmap_threshold, 32 << 20)
    )
    return _MALLOC_TUNED


_MALLOC_TUNED = False


class BatchGame:
    """``n`` games of ``config`` (any numbers of pursuers and evaders), as arrays of shape
    (n, cars) with cars ordered as ``config.agents``. ``x``, ``y`` (px, in the arena's own
    frame) and ``heading`` (rad, not wrapped: pymunk's body angle) are the cars' poses;
    arena ``a`` lies at ``offset[a]`` in the space."""

    hash_count = 2.5
    """Spatial hash table size, per arena (cells are one arena spacing wide)."""
    tune_malloc = True
    """Call ``keep_freed_memory()`` when an instance is made (see there)."""

    def __init__(self, config: GameConfig, n: int) -> None:
        if config.realistic:
            raise ValueError("batched arenas play the ideal game: turn the realism options off")
        if n < 1:
            raise ValueError(f"the number of arenas must be >= 1, got {n}")
        self.config, self.n = config, n
        if self.tune_malloc:
            keep_freed_memory()
        self.n_p, self.n_cars = config.n_pursuers, config.n_pursuers + config.n_evaders
        c, n_p = self.n_cars, self.n_p
        self.speed = np.array([config.pursuer_speed] * n_p + [config.evader_speed] * (c - n_p))
        self.max_turn = np.array(
            [config.pursuer_turn_rate] * n_p + [config.evader_turn_rate] * (c - n_p)
        )
        x0, y0, x1, y1 = config.arena
        gap = 6 * max(config.capture_radius, config.target_radius)
        spacing = max(x1 - x0, y1 - y0) + 2 * gap
        cols = math.ceil(math.sqrt(n))
        k = np.arange(n)
        # each arena (and its target) in the middle of one hash cell
        origin = np.stack([(k % cols) * spacing, (k // cols) * spacing], axis=1)
        self.offset = origin + np.array([gap - x0, gap - y0])  # arena -> space frame, (n, 2)
        space = pymunk.Space()
        space.use_spatial_hash(spacing, max(1000, int(self.hash_count * n)))
        space.collision_persistence = 1  # the cached arbiters are this step's contacts
        self.bodies: list[pymunk.Body] = []
        r = config.car_radius
        for a in range(n):
            ox, oy = self.offset[a]
            for i in range(c):
                kind = PURSUER if i < n_p else EVADER
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
                body.position = (ox + x0 + 1.0, oy + y0 + 1.0)
                space.add(body, _sensor(pymunk.Circle(body, r), kind))
                self.bodies.append(body)
            if config.target is not None:
                tx, ty = config.target
                circle = pymunk.Circle(space.static_body, config.target_radius, (ox + tx, oy + ty))
                space.add(_sensor(circle, TARGET))
        self.space = space
        buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()  # also the static body's
        where = {int(body_id): k for k, body_id in enumerate(ids)}
        slots = np.array([where[b.id] for b in self.bodies])
        if not np.array_equal(slots, np.arange(n * c)):
            raise RuntimeError("pymunk lists bodies out of insertion order: unsupported")
        # cars' records first, in insertion order; the static body's record is zero
        self._records = np.zeros((len(ids), 3))
        self._car_records = self._records[: n * c].reshape(n, c, 3)
        self._set = pb.Buffer()
        self._set.set_float_buf(self._records)
        order = np.argsort(ids)  # body id -> flat car index (-1: the static body, the target)
        self._ids, self._car_of = ids[order], np.where(order < n * c, order, -1)
        self._arbiters = pb.Buffer()
        self.x = np.zeros((n, c))
        self.y = np.zeros((n, c))
        self._px = np.zeros((n, c))  # x, y in the space's frame: pymunk's numbers exactly
        self._py = np.zeros((n, c))
        self.heading = np.zeros((n, c))
        self.turn = np.zeros((n, c))
        self.alive = np.zeros((n, c), dtype=bool)
        self.steps = np.zeros(n, dtype=np.int64)
        self.opponent = np.zeros((n, c), dtype=np.int64)
        self.opponent[:, :n_p] = n_p  # 1v1: fixed for good; N-player: _assign
        self._captures = np.zeros(n, dtype=np.int64)
        self._reached = np.zeros(n, dtype=np.int64)
        self._cos, self._sin = np.ones((n, c)), np.zeros((n, c))
        self._rate_max = rate_bound(config)
        self._c, self._far = closing_speed(config), reinforcement_far(config)
        self._bounds = (x0, y0, x1, y1)
        self._before: tuple[np.ndarray, np.ndarray | None] | None = None
        self._series = 0.5 * config.dt * self.max_turn.max() <= _SERIES
        self._speed = np.tile(self.speed, (n, 1))  # contiguous: the kernel's arrays all are
        self._swap = np.arange(n * 2).reshape(n, 2)[:, ::-1].copy()  # 1v1: the other car

    # ---- state in and out ---------------------------------------------------------------
    def _write_poses(self, which: np.ndarray) -> None:
        """Place the cars of arenas ``which`` at their poses of ``x``, ``y``, ``heading``,
        body by body (a reset restarts a few arenas per step: cheaper than a batched pass
        over every body)."""
        c = self.n_cars
        cars = (which[:, None] * c + np.arange(c)).ravel().tolist()
        px = self._px[which].ravel().tolist()
        py = self._py[which].ravel().tolist()
        angles = self.heading[which].ravel().tolist()
        if _chipmunk is None:
            handles = [self.bodies[k] for k in cars]
            set_position, set_angle = _set_position, _set_angle
        else:  # Chipmunk's own setters through pymunk's cffi module, as twocars.arena
            handles = [self.bodies[k]._body for k in cars]
            set_position, set_angle = _chipmunk.cpBodySetPosition, _chipmunk.cpBodySetAngle
        for handle, x, y, th in zip(handles, px, py, angles, strict=True):
            set_position(handle, (x, y))
            set_angle(handle, th)

    def poses(self) -> np.ndarray:
        """The cars' poses read back from pymunk, (n, cars, 3): x, y in the space's frame
        (the arena's plus ``offset``), angle."""
        buf = pb.Buffer()
        pb.get_space_bodies(self.space, _POSE, buf)
        data = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 3)
        data = data[: self.n * self.n_cars].reshape(self.n, self.n_cars, 3)
        return np.stack([data[..., 1], data[..., 2], data[..., 0]], axis=-1)

    def reset(
        self,
        starts: list[Start] | None = None,
        mask: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Restart the arenas of ``mask`` (default all) from ``starts`` (one per restarted
        arena, each ``{agent: (x, y, heading)}``) or from the seeded bulk sampler
        (``twocars.starts.sample_poses``)."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        which = np.flatnonzero(mask)
        if starts is None:
            rng = rng if rng is not None else np.random.default_rng()
            self.reset_poses(sample_poses(self.config, rng, len(which)), which)
            return
        if len(starts) != len(which):
            raise ValueError(f"{len(which)} arenas to reset, {len(starts)} starts given")
        self.reset_poses(start_poses(self.config, starts), which)

    def reset_poses(self, pose: np.ndarray, which: np.ndarray) -> None:
        """Restart arenas ``which`` (indices) with the cars at ``pose`` (k, cars, 3): x, y,
        heading in the arena frame."""
        if len(which) == 0:
            return
        self.x[which], self.y[which], self.heading[which] = pose[..., 0], pose[..., 1], pose[..., 2]
        self._px[which] = self.x[which] + self.offset[which, :1]
        self._py[which] = self.y[which] + self.offset[which, 1:]
        self._cos[which], self._sin[which] = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        self.turn[which] = 0.0
        self.alive[which] = True
        self.steps[which] = 0
        self._captures[which] = 0
        self._reached[which] = 0
        self._write_poses(which)
        self._before = None
        if self.n_cars > 2:
            self._assign()

    def _assign(self) -> None:
        """Each pursuer chases its nearest live evader; each evader watches its nearest live
        pursuer; a car with no live opponent keeps its last one."""
        n_p = self.n_p
        dx = self.x[:, None, n_p:] - self.x[:, :n_p, None]
        dy = self.y[:, None, n_p:] - self.y[:, :n_p, None]
        d = np.hypot(dx, dy)  # (n, pursuers, evaders)
        d_e = np.where(self.alive[:, None, n_p:], d, np.inf)
        d_p = np.where(self.alive[:, :n_p, None], d, np.inf)
        has_e = self.alive[:, n_p:].any(axis=1)[:, None]
        has_p = self.alive[:, :n_p].any(axis=1)[:, None]
        self.opponent[:, :n_p] = np.where(has_e, n_p + d_e.argmin(axis=2), self.opponent[:, :n_p])
        self.opponent[:, n_p:] = np.where(has_p, d_p.argmin(axis=1), self.opponent[:, n_p:])

    def _opponents(self, values: np.ndarray, rows: Any = slice(None)) -> np.ndarray:
        """Each car's opponent's entry of ``values`` (arenas ``rows``, cars), contiguous."""
        if self.n_cars == 2:  # (a flat take: values[:, [1, 0]] would come out F-ordered)
            return np.take(values.reshape(-1), self._swap[: len(values)])
        return np.take_along_axis(values, self.opponent[rows], 1)

    def over(self) -> np.ndarray:
        """The arenas whose game is over (no car playing), (n,) bool."""
        return ~_any_car(self.alive)

    def observe(self, which: np.ndarray | None = None) -> np.ndarray:
        """Every car's observation, shape (n, cars, SIZE), float32 (``twocars.observation``);
        with ``which`` (arena indices) only those arenas', (len(which), cars, SIZE)."""
        rows: Any = slice(None) if which is None else np.asarray(which)
        x, y, cos, sin = self.x[rows], self.y[rows], self._cos[rows], self._sin[rows]
        heading, speed = wrap_array(self.heading[rows]), self._speed[rows]

        def opp(values: np.ndarray) -> np.ndarray:
            return self._opponents(values, rows)

        values = relative(
            x, y, heading, speed, self.turn[rows], opp(x), opp(y), opp(heading), opp(speed),
            self.config.target, self._rate_max, self.config.car_radius, xp=ARRAY,
            trig=(cos, sin, opp(cos), opp(sin)),
        )  # fmt: skip
        out = np.empty((*x.shape, SIZE), dtype=np.float32)
        for k, v in enumerate(values):
            out[..., k] = v
        return out

    # ---- one joint step of every arena --------------------------------------------------
    def step(self, steering: np.ndarray, max_cycles: int | None = None):
        """Move every live car (``steering`` of shape (n, cars), clipped to [-1, 1]; NaN is an
        error) for one dt. Returns (obs, rewards, terminated, truncated, outcome) arrays of
        shape (n, cars); ``outcome`` codes are ``OUTCOMES`` (0: still playing)."""
        cfg, n_p = self.config, self.n_p
        steering = np.asarray(steering, dtype=np.float64)
        if steering.shape != self.x.shape:
            raise ValueError(f"steering must have shape {self.x.shape}, got {steering.shape}")
        if not np.isfinite(steering).all():
            bad = np.argwhere(~np.isfinite(steering))[0]
            raise ValueError(f"steering of arena {bad[0]}, {cfg.agents[bad[1]]} is not finite")
        playing = self.alive.copy()
        if self._before is None:  # distances to the opponents before the step
            self._before = (self._pair_distance(), self._target_distance())
        d0, t0 = self._before
        dt = cfg.dt
        w = self.max_turn * np.clip(steering, -1.0, 1.0)  # Eqs 19-20
        w[~playing] = 0.0
        half = (0.5 * dt) * w
        v = self.speed * _sinc_half(half, self._series)  # along the chord of the arc
        v[~playing] = 0.0
        chord = self.heading + half  # exact for a constant steering
        cos_c, sin_c = np.cos(chord), np.sin(chord)
        rec = self._car_records
        np.multiply(v, cos_c, out=rec[..., 0])
        np.multiply(v, sin_c, out=rec[..., 1])
        rec[..., 2] = w
        pb.set_space_bodies(self.space, _VEL, self._set)
        self.space.step(dt)  # the physics: one space.step for every arena
        # pymunk's kinematic integration, mirrored: p + v dt, angle + w dt
        self._px += rec[..., 0] * dt
        self._py += rec[..., 1] * dt
        self.x = self._px - self.offset[:, :1]
        self.y = self._py - self.offset[:, 1:]
        self.heading += w * dt
        # the new heading's cos and sin from the chord's (mid-arc) by angle addition
        cos_h, sin_h = _cos_sin(half, self._series)
        self._cos = cos_c * cos_h - sin_c * sin_h
        self._sin = sin_c * cos_h + cos_c * sin_h
        self.turn = w
        self.steps += _any_car(playing)
        # step rewards: Eqs 43-45 for pursuers, progress for evaders (the same opponents)
        d1, t1 = self._pair_distance(), self._target_distance()
        rewards = np.empty(self.x.shape)
        rewards[:, :n_p] = reinforcement(
            d1[:, :n_p], (d1[:, :n_p] - d0[:, :n_p]) / dt, self._c, cfg.capture_radius,
            self._far, xp=np,
        )  # fmt: skip
        change = None if t1 is None else t1 - t0  # type: ignore[operator]
        rewards[:, n_p:] = evader_progress(d1[:, n_p:] - d0[:, n_p:], change, cfg)
        rewards[~playing] = 0.0
        outcome = np.zeros(self.x.shape, dtype=np.int64)
        self._resolve(playing, outcome, rewards)
        live = self.alive
        active = _any_car(playing)
        no_evader = active & ~_any_car(live[:, n_p:])
        no_pursuer = active & ~_any_car(live[:, :n_p]) & ~no_evader
        if no_evader.any() or no_pursuer.any():
            decided = np.where(
                self._reached > 0, REACHED, np.where(self._captures > 0, CAPTURED, OPPONENTS_OUT)
            )
            end = live & (no_evader | no_pursuer)[:, None]
            outcome = np.where(end & no_evader[:, None], decided[:, None], outcome)
            outcome = np.where(end & no_pursuer[:, None], OPPONENTS_OUT, outcome)
        else:
            end = np.zeros(self.x.shape, dtype=bool)
        limit = cfg.max_cycles if max_cycles is None else max_cycles
        timed = (self.steps >= limit)[:, None] & live & ~end  # truncation, not termination
        outcome[timed] = TIME_OUT
        if cfg.target is None:  # surviving the classic game
            rewards[:, n_p:] += np.where(timed[:, n_p:], cfg.capture_reward, 0.0)
        self.alive &= ~(end | timed)
        terminated = playing & (outcome > 0) & (outcome != TIME_OUT)
        truncated = playing & (outcome == TIME_OUT)
        self._before = (d1, t1)  # the next step's, unless opponents change
        if self.n_cars > 2:
            self._assign()
            self._before = None
        return self.observe(), rewards, terminated, truncated, outcome

    def _pair_distance(self) -> np.ndarray:
        """Each car's distance to its current opponent, (n, cars)."""
        opp = self._opponents
        return np.sqrt((opp(self.x) - self.x) ** 2 + (opp(self.y) - self.y) ** 2)

    def _target_distance(self) -> np.ndarray | None:
        if self.config.target is None:
            return None
        tx, ty = self.config.target
        ex, ey = self.x[:, self.n_p :], self.y[:, self.n_p :]
        return np.sqrt((tx - ex) ** 2 + (ty - ey) ** 2)

    def _contacts(self) -> np.ndarray:
        """This step's contacts from pymunk's arbiters: (car, car) pairs and (car, -1) for a
        car on its target, as flat car indices (arena * cars + car)."""
        buf = self._arbiters
        buf.clear()
        pb.get_space_arbiters(self.space, _PAIRS, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        cars = self._car_of[np.searchsorted(self._ids, ids)].reshape(-1, 2)
        return np.sort(cars, axis=1)[:, ::-1]  # the larger index first: (evader, other)

    def _resolve(self, playing: np.ndarray, outcome: np.ndarray, rewards: np.ndarray) -> None:
        """Contacts and walls: capture first, then the target, then the walls."""
        cfg, n_p = self.config, self.n_p
        pairs = self._contacts()
        flat_playing = playing.reshape(-1)
        ev, other = pairs[:, 0], pairs[:, 1]
        ok = flat_playing[ev] & ((other < 0) | flat_playing[np.maximum(other, 0)])
        ev, other = ev[ok], other[ok]
        out = np.zeros(self.x.shape, dtype=bool)
        flat_out = out.reshape(-1)
        caught = ev[other >= 0]  # pursuer-evader pairs (the filters allow no other car pair)
        if len(caught):
            flat_out[caught] = True
            captured = out.copy()
            count = np.bincount(np.unique(caught) // self.n_cars, minlength=self.n)
            outcome[captured] = CAPTURED
            rewards[captured] -= cfg.capture_reward
            rewards[:, :n_p] += np.where(playing[:, :n_p], cfg.capture_reward, 0.0) * count[:, None]
            self._captures += count
        home = ev[other < 0]
        home = home[~flat_out[home]]
        if len(home):
            reached = np.zeros(self.x.shape, dtype=bool)
            reached.reshape(-1)[home] = True
            out |= reached
            count = np.bincount(np.unique(home) // self.n_cars, minlength=self.n)
            outcome[reached] = REACHED
            rewards[reached] -= cfg.loss_reward
            rewards[:, :n_p] += np.where(playing[:, :n_p], cfg.loss_reward, 0.0) * count[:, None]
            self._reached += count
        x0, y0, x1, y1 = self._bounds
        x, y = self.x, self.y
        left = playing & ~out & ((x < x0) | (x > x1) | (y < y0) | (y > y1))
        if left.any():
            out |= left
            outcome[left] = LEFT
            rewards[left] += cfg.loss_reward
        if out.any():  # out of the game, like twocars.arena.Arena.remove
            self.alive &= ~out
            self.turn = np.where(out, 0.0, self.turn)


def start_poses(config: GameConfig, starts: list[Start]) -> np.ndarray:
    """Starts (``{agent: (x, y, heading)}``) as a (k, cars, 3) array in agent order."""
    names = config.agents
    pose = np.array([[start[nm] for nm in names] for start in starts], dtype=np.float64)
    return pose.reshape(len(starts), len(names), 3)


def _cos_sin(half: np.ndarray, series: bool) -> tuple[np.ndarray, np.ndarray]:
    """cos(h), sin(h) of the half turn (Taylor series with ``series``, as ``_sinc_half``)."""
    if not series:
        return np.cos(half), np.sin(half)
    h2 = half * half
    cos = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)))
    return cos, half * _sinc_half(half, True)


def _any_car(mask: np.ndarray) -> np.ndarray:
    """``mask.any(axis=1)`` for (n, cars) masks, column by column: numpy's reduction over a
    short axis costs 10x more."""
    out = mask[:, 0].copy()
    for k in range(1, mask.shape[1]):
        out |= mask[:, k]
    return out


def steer_many(policies: Any, obs: np.ndarray, alive: np.ndarray | None = None) -> np.ndarray:
    """Steering of every car (of the ``alive`` mask) from per-car policies (a list, one per
    car): a policy's ``batch(rows)`` when it has one, else row by row; 0 for the others."""
    out = np.zeros(obs.shape[:2])
    for i, policy in enumerate(policies):
        rows = np.arange(obs.shape[0]) if alive is None else np.flatnonzero(alive[:, i])
        if hasattr(policy, "batch"):  # a law with an array version (twocars.policies)
            if len(rows):
                out[rows, i] = policy.batch(obs[rows, i])
            continue
        for a in rows:
            out[a, i] = policy(obs[a, i])
    return out
