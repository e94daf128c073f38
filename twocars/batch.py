"""Batched arenas: N independent games in one pymunk ``Space``, stepped as arrays.

The arenas lie side by side on a grid, far enough apart that nothing of one can touch
anything of another (and each car's shape filter touches only the other side, the target
and the walls), in a spatial hash. Velocities go in and poses come out through
``pymunk.batch`` with numpy buffers; pymunk's collision handlers report captures, arrivals
and departures as in ``twocars.arena``. Observations and rewards come from the same kernels
as the single env (``twocars.observation.relative`` and ``twocars.rewards`` with
``xp=numpy``), so a batched game reproduces the single env's trajectories and outcomes.

Cars whose game is over stand still (velocity 0) and their contacts are ignored until the
arena is reset. ``BatchGame.step`` does not reset by itself; ``reset(mask=...)`` restarts
chosen arenas (the vector env resets finished ones at the next step: Gymnasium's
"next-step" autoreset).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb

from twocars.arena import _CATEGORY, _MASK, EVADER, PURSUER, TARGET, WALL
from twocars.config import GameConfig
from twocars.observation import SIZE, rate_bound, relative
from twocars.rewards import closing_speed, evader_progress, reinforcement, reinforcement_far
from twocars.starts import Start, sample_start

CAPTURED, REACHED, LEFT, TIME_OUT, OPPONENTS_OUT = 1, 2, 3, 4, 5
OUTCOMES = {0: None, CAPTURED: "captured", REACHED: "reached_target", LEFT: "left_arena",
            TIME_OUT: "time_out", OPPONENTS_OUT: "opponents_out"}  # fmt: skip
_SET = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE


class BatchGame:
    """``n`` games of ``config`` (any numbers of pursuers and evaders), as arrays of shape
    (n, cars) with cars ordered as ``config.agents``."""

    hash_cell = 1.0
    """Spatial hash cell, in arena spacings (about one cell per arena measured fastest)."""
    hash_count = 2.5
    """Spatial hash table size, per arena."""

    def __init__(self, config: GameConfig, n: int) -> None:
        if config.realistic:
            raise ValueError("batched arenas play the ideal game: turn the realism options off")
        if n < 1:
            raise ValueError(f"the number of arenas must be >= 1, got {n}")
        self.config, self.n = config, n
        self.n_p, self.n_cars = config.n_pursuers, config.n_pursuers + config.n_evaders
        c = self.n_cars
        self.speed = np.array(
            [config.pursuer_speed] * self.n_p + [config.evader_speed] * (c - self.n_p)
        )
        self.max_turn = np.array(
            [config.pursuer_turn_rate] * self.n_p + [config.evader_turn_rate] * (c - self.n_p)
        )
        x0, y0, x1, y1 = config.arena
        spacing = max(x1 - x0, y1 - y0) + 6 * config.capture_radius
        cols = math.ceil(math.sqrt(n))
        k = np.arange(n)
        self.offset = np.stack([(k % cols) * spacing, (k // cols) * spacing], axis=1)  # (n, 2)
        space = pymunk.Space()
        space.use_spatial_hash(spacing * self.hash_cell, max(1000, int(self.hash_count * n)))
        self._owner: dict[pymunk.Shape, tuple[int, int]] = {}
        self.bodies: list[pymunk.Body] = []
        r = config.car_radius
        for a in range(n):
            ox, oy = self.offset[a]
            for i in range(c):
                kind = PURSUER if i < self.n_p else EVADER
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
                body.position = (ox + x0 + 1.0, oy + y0 + 1.0)
                shape = _sensor(pymunk.Circle(body, r), kind)
                space.add(body, shape)
                self._owner[shape] = (a, i)
                self.bodies.append(body)
            static = space.static_body
            if config.target is not None:
                tx, ty = config.target
                space.add(
                    _sensor(pymunk.Circle(static, config.target_radius, (ox + tx, oy + ty)), TARGET)
                )
            corners = [
                (ox + x0 - r, oy + y0 - r),
                (ox + x1 + r, oy + y0 - r),
                (ox + x1 + r, oy + y1 + r),
                (ox + x0 - r, oy + y1 + r),
            ]
            for p, q in zip(corners, corners[1:] + corners[:1], strict=True):
                space.add(_sensor(pymunk.Segment(static, p, q, 0.0), WALL))
        for types, kind in (
            ((PURSUER, EVADER), PURSUER),
            ((EVADER, TARGET), TARGET),
            ((PURSUER, WALL), WALL),
            ((EVADER, WALL), WALL),
        ):
            space.on_collision(*types, begin=self._begin, data=kind)
        self.space = space
        buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).tolist()
        where = {body_id: k for k, body_id in enumerate(ids)}  # records also hold static bodies
        self._slots = np.array([where[b.id] for b in self.bodies])  # the cars' records
        self._records = len(ids)
        self._pending: list[tuple[int, int, int, int]] = []
        self._set = pb.Buffer()
        self._get = pb.Buffer()
        self.x = np.zeros((n, c))
        self.y = np.zeros((n, c))
        self.heading = np.zeros((n, c))
        self.turn = np.zeros((n, c))
        self.alive = np.zeros((n, c), dtype=bool)
        self.steps = np.zeros(n, dtype=np.int64)
        self.opponent = np.zeros((n, c), dtype=np.int64)
        self._captures = np.zeros(n, dtype=np.int64)
        self._reached = np.zeros(n, dtype=np.int64)
        self._rate_max = rate_bound(config)
        self._c, self._far = closing_speed(config), reinforcement_far(config)

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: int) -> None:
        a, b = arbiter.shapes
        arena, i = self._owner[a]
        j = self._owner[b][1] if b in self._owner else -1
        self._pending.append((kind, arena, i, j))

    # ---- state in and out ---------------------------------------------------------------
    def _write(self, fields: pb.BodyFields, values: np.ndarray) -> None:
        """Set ``fields`` (3 floats per body) of every car; the other records are the static
        body's, whose pose and velocity are zero."""
        records = np.zeros((self._records, 3))
        records[self._slots] = np.asarray(values, dtype=np.float64).reshape(-1, 3)
        self._set_buffer = records  # kept alive while pymunk reads it
        self._set.set_float_buf(records)
        pb.set_space_bodies(self.space, fields, self._set)

    def _read(self) -> None:
        self._get.clear()
        pb.get_space_bodies(self.space, _POSE, self._get)
        data = np.frombuffer(self._get.float_buf(), dtype=np.float64).reshape(self._records, 3)
        data = data[self._slots].reshape(self.n, self.n_cars, 3)
        self.heading[:] = data[..., 0]
        self.x[:] = data[..., 1] - self.offset[:, None, 0]
        self.y[:] = data[..., 2] - self.offset[:, None, 1]

    def reset(
        self,
        starts: list[Start] | None = None,
        mask: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Restart the arenas of ``mask`` (default all) from ``starts`` (one per restarted
        arena) or from the seeded sampler."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        which = np.flatnonzero(mask)
        if starts is None:
            rng = rng if rng is not None else np.random.default_rng()
            starts = [sample_start(self.config, rng) for _ in which]
        if len(starts) != len(which):
            raise ValueError(f"{len(which)} arenas to reset, {len(starts)} starts given")
        names = self.config.agents
        self._read()
        pose = np.stack([self.heading, self.x, self.y], axis=-1)
        for a, start in zip(which, starts, strict=True):
            pose[a] = [(start[nm][2], start[nm][0], start[nm][1]) for nm in names]
        pose[..., 1] += self.offset[:, None, 0]
        pose[..., 2] += self.offset[:, None, 1]
        self._write(_POSE, pose)
        self._read()
        self.turn[which] = 0.0
        self.alive[which] = True
        self.steps[which] = 0
        self._captures[which] = 0
        self._reached[which] = 0
        self._assign()
        self._pending = [p for p in self._pending if not mask[p[1]]]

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

    def observe(self) -> np.ndarray:
        """Every car's observation, shape (n, cars, SIZE), float32 (``twocars.observation``)."""
        take = np.take_along_axis
        j = self.opponent
        speed = np.broadcast_to(self.speed, self.x.shape)
        values = relative(
            self.x, self.y, self.heading, speed, self.turn,
            take(self.x, j, 1), take(self.y, j, 1), take(self.heading, j, 1), take(speed, j, 1),
            self.config.target, self._rate_max, self.config.car_radius, xp=np,
        )  # fmt: skip
        out = np.empty((*self.x.shape, SIZE), dtype=np.float32)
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
        if not np.all(np.isfinite(steering)):
            bad = np.argwhere(~np.isfinite(steering))[0]
            raise ValueError(f"steering of arena {bad[0]}, {cfg.agents[bad[1]]} is not finite")
        steering = np.clip(steering, -1.0, 1.0)
        playing = self.alive.copy()
        d0, t0 = self._pair_distance(), self._target_distance()
        dt = cfg.dt
        w = np.where(playing, self.max_turn * steering, 0.0)  # Eqs 19-20
        half = 0.5 * w * dt
        safe = np.where(half == 0.0, 1.0, half)
        v = np.where(playing, self.speed * np.where(half == 0.0, 1.0, np.sin(safe) / safe), 0.0)
        chord = self.heading + half  # the arc's chord: exact for a constant steering
        self._write(_SET, np.stack([v * np.cos(chord), v * np.sin(chord), w], axis=-1))
        self.space.step(dt)  # the physics: one space.step for every arena
        self.turn = w
        self._read()
        self.steps += playing.any(axis=1)
        # step rewards: Eqs 43-45 for pursuers, progress for evaders (the same opponents)
        d1, t1 = self._pair_distance(), self._target_distance()
        rewards = np.zeros(self.x.shape)
        rewards[:, :n_p] = reinforcement(
            d1[:, :n_p],
            (d1[:, :n_p] - d0[:, :n_p]) / dt,
            self._c,
            cfg.capture_radius,
            self._far,
            xp=np,
        )
        change = None if t1 is None else t1 - t0  # type: ignore[operator]
        rewards[:, n_p:] = evader_progress(d1[:, n_p:] - d0[:, n_p:], change, cfg)
        rewards[~playing] = 0.0
        outcome = np.zeros(self.x.shape, dtype=np.int64)
        self._resolve(playing, outcome, rewards)
        live = self.alive
        active = playing.any(axis=1)
        no_evader = active & ~live[:, n_p:].any(axis=1)
        no_pursuer = active & ~live[:, :n_p].any(axis=1) & ~no_evader
        decided = np.where(
            self._reached > 0, REACHED, np.where(self._captures > 0, CAPTURED, OPPONENTS_OUT)
        )
        end = np.zeros(self.x.shape, dtype=bool)
        end[no_evader] = live[no_evader]
        end[no_pursuer] = live[no_pursuer]
        outcome = np.where(end & no_evader[:, None], decided[:, None], outcome)
        outcome = np.where(end & no_pursuer[:, None], OPPONENTS_OUT, outcome)
        limit = cfg.max_cycles if max_cycles is None else max_cycles
        timed = (self.steps >= limit)[:, None] & live & ~end  # truncation, not termination
        outcome[timed] = TIME_OUT
        if cfg.target is None:  # surviving the classic game
            rewards[:, n_p:] += np.where(timed[:, n_p:], cfg.capture_reward, 0.0)
        self.alive &= ~(end | timed)
        terminated = playing & (outcome > 0) & (outcome != TIME_OUT)
        truncated = playing & (outcome == TIME_OUT)
        if self.n_cars > 2 or terminated.any():
            self._assign()
        return self.observe(), rewards, terminated, truncated, outcome

    def _pair_distance(self) -> np.ndarray:
        """Each car's distance to its current opponent, (n, cars)."""
        j = self.opponent
        return np.hypot(
            np.take_along_axis(self.x, j, 1) - self.x, np.take_along_axis(self.y, j, 1) - self.y
        )

    def _target_distance(self) -> np.ndarray | None:
        if self.config.target is None:
            return None
        tx, ty = self.config.target
        return np.hypot(tx - self.x[:, self.n_p :], ty - self.y[:, self.n_p :])

    def _resolve(self, playing: np.ndarray, outcome: np.ndarray, rewards: np.ndarray) -> None:
        """The handlers' reports: capture first, then the target, then the walls."""
        cfg, n_p = self.config, self.n_p
        pending = sorted(p for p in self._pending if playing[p[1], p[2]])
        self._pending.clear()
        out: set[tuple[int, int]] = set()
        for kind, a, _, j in pending:
            if kind == PURSUER and (a, j) not in out and playing[a, j]:
                out.add((a, j))
                outcome[a, j] = CAPTURED
                rewards[a, j] -= cfg.capture_reward
                rewards[a, :n_p] += np.where(playing[a, :n_p], cfg.capture_reward, 0.0)
                self._captures[a] += 1
        for kind, a, i, _ in pending:
            if kind == TARGET and (a, i) not in out:
                out.add((a, i))
                outcome[a, i] = REACHED
                rewards[a, i] -= cfg.loss_reward
                rewards[a, :n_p] += np.where(playing[a, :n_p], cfg.loss_reward, 0.0)
                self._reached[a] += 1
        for kind, a, i, _ in pending:
            if kind == WALL and (a, i) not in out:
                out.add((a, i))
                outcome[a, i] = LEFT
                rewards[a, i] += cfg.loss_reward
        for a, i in out:  # out of the game, like twocars.arena.Arena.remove
            self.alive[a, i] = False
            self.turn[a, i] = 0.0


def _sensor(shape: pymunk.Shape, kind: int) -> pymunk.Shape:
    shape.sensor = True
    shape.collision_type = kind
    shape.filter = pymunk.ShapeFilter(categories=_CATEGORY[kind], mask=_MASK[kind])
    return shape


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
