"""Batched arenas: N independent games in one pymunk ``Space``, stepped as arrays.

pymunk's side (the arenas on a grid, velocities in and contacts out through ``pymunk.batch``)
is ``twocars.grid``; the rules are ``twocars.rules``, applied to every arena at once.

The positions are mirrored in numpy: pymunk integrates a kinematic body as ``p + v dt``,
and ``BatchGame`` applies the same float operations to the same numbers (``poses()`` reads
pymunk's back; a test checks they agree bit for bit). A restarted arena's observation
starts from its start pose at once; at the next step its bodies get (start - body) / dt
more velocity, which lands them on start + move within ulps (no call into pymunk per body).
The headings are numpy's (a disc's contacts do not depend on its angle, which would cost
Chipmunk a sin and a cos per body per step; ``pymunk_angles`` gives them to it), their
cosines and sines carried by angle addition with the half turns' Taylor series (within
1e-14 of np.cos over a whole game, tested).

The game is the single env's: the same Eqs 19-20 steering with exact arc integration, the
same observation kernel (``twocars.observation.relative`` with ``xp=ARRAY``, run once per
step: its distances serve the rewards), rewards (``twocars.rewards``) and rules. The static
geometry is tested as arrays, with Chipmunk's own rules on pymunk's own numbers: a car
leaves when its centre crosses the arena's boundary (when its disc would touch the single
arena's offset walls); an evader is on the target by Chipmunk's circle-circle test on the
mirrored positions (in pymunk's static index the 4096 targets cost as much per step as all
8192 cars' shapes, measured). A test checks that batched games reproduce the single env's
observations, rewards, terminations and outcomes. Where a step's time goes:
``docs/batched_step.md``; several cores: ``twocars.workers``.

Cars whose game is over stand still (velocity 0) and their contacts are ignored until the
arena is reset. ``BatchGame.step`` does not reset by itself; ``reset(mask=...)`` restarts
chosen arenas (the vector env resets finished ones at the next step: Gymnasium's
"next-step" autoreset).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pymunk.batch as pb

from twocars import rules
from twocars.config import GameConfig, is_integer
from twocars.grid import MEMORY_LIMIT, CarSpace, bytes_needed
from twocars.observation import ARRAY, index, rate_bound, relative
from twocars.outcomes import CAPTURED, TIME_OUT
from twocars.rewards import closing_speed, evader_progress, reinforcement, reinforcement_far
from twocars.series import half_turn, series
from twocars.starts import Start, reset_request, validate_poses

_D, _TD, _EPS_DOT, _LOS_RATE = index("distance", "target_distance", "eps_dot", "los_rate")


class BatchGame:
    """``n`` games of ``config`` (any numbers of pursuers and evaders), as arrays of shape
    (n, cars) with cars ordered as ``config.agents``. ``x``, ``y`` (px, in the arena's own
    frame) and ``heading`` (rad, not wrapped) are the cars' poses; arena ``a`` lies at
    ``offset[a]`` in the space."""

    def __init__(
        self,
        config: GameConfig,
        n: int,
        *,
        pymunk_angles: bool = False,
        hash_count: float = 2.5,
        place: tuple[int, int] | None = None,
    ) -> None:
        """``n`` arenas of ``config``. ``pymunk_angles``: give pymunk the headings too (off:
        a disc's contacts do not depend on its angle, which costs Chipmunk a sin and a cos
        per body per step, 12% of the step at 4096 arenas, measured; the game is the same,
        tested). ``hash_count``: pymunk's spatial hash size per arena. ``place``: (first,
        total) for a shard of a larger grid (``twocars.workers``). With many arenas, call
        ``twocars.malloc.keep_freed_memory()`` once (process-wide)."""
        if config.realistic:
            raise ValueError("batched arenas play the ideal game: turn the realism options off")
        if not is_integer(n) or n < 1:
            raise ValueError(f"the number of arenas must be an integer >= 1, got {n!r}")
        n = int(n)
        need = bytes_needed(config, n)
        if need > MEMORY_LIMIT:
            raise ValueError(
                f"{n} arenas of {config.n_pursuers} pursuers and {config.n_evaders} evaders "
                f"need about {need / 2**30:.1f} GiB, more than {MEMORY_LIMIT / 2**30:.1f} GiB "
                "(half this machine's memory): use fewer arenas"
            )
        self.config, self.n = config, n
        self.n_p, self.n_cars = config.n_pursuers, config.n_pursuers + config.n_evaders
        c, n_p = self.n_cars, self.n_p
        speed, max_turn = rules.car_constants(config)
        self.speed, self.max_turn = np.array(speed), np.array(max_turn)
        self.grid = CarSpace(config, n, bool(pymunk_angles), hash_count, place)  # pymunk's
        self.space, self.offset, self._angles = self.grid.space, self.grid.offset, self.grid.angles
        self._car_records = self.grid.records  # the velocities go straight into these
        x0, y0, x1, y1 = config.arena
        self.x = np.zeros((n, c))
        self.y = np.zeros((n, c))
        self.heading = np.zeros((n, c))
        # pymunk's bodies, mirrored: x, y in the space's frame (and the angle with
        # pymunk_angles), its numbers exactly
        self._px = np.repeat(self.offset[:, :1] + (x0 + 1.0), c, axis=1)
        self._py = np.repeat(self.offset[:, 1:] + (y0 + 1.0), c, axis=1)
        self._angle = np.zeros((n, c))
        self._restarted = np.zeros(n, dtype=bool)  # since the last step: pymunk's bodies to move
        self._started = np.zeros(n, dtype=bool)  # reset at least once
        self._ready = False  # every arena has been reset
        self._start = np.zeros((n, c, 3))  # their starts: x, y in the space's frame, angle
        self._start_offset = np.concatenate([self.offset, np.zeros((n, 1))], axis=1)[:, None]
        self.turn = np.zeros((n, c))
        self.alive = np.zeros((n, c), dtype=bool)
        self.steps = np.zeros(n, dtype=np.int64)
        self.opponent = np.zeros((n, c), dtype=np.int64)
        self.opponent[:, :n_p] = n_p  # 1v1: fixed for good; N-player: _assign
        self._captures = np.zeros(n, dtype=np.int64)
        self._reached = np.zeros(n, dtype=np.int64)
        self.capture_point = np.full((n, 2), np.nan)
        """Where the last evader captured in each arena was (x, y in the arena's frame; NaN
        before a capture): the interception point the single env reports."""
        self._cos, self._sin = np.ones((n, c)), np.zeros((n, c))
        self._rate_max = rate_bound(config)
        self._c, self._far = closing_speed(config), reinforcement_far(config)
        self._bounds = (x0, y0, x1, y1)
        self._before: tuple[np.ndarray, np.ndarray | None] | None = None
        self._series = series(0.5 * config.dt * self.max_turn.max())
        # per-car constants as whole (n, cars) arrays: numpy broadcasts a (cars,) row slowly
        self._speed, self._max_turn = np.tile(self.speed, (n, 1)), np.tile(self.max_turn, (n, 1))
        self._pursuer = np.tile(np.arange(c) < n_p, (n, 1))
        # every opponent is of the other side: its speed is the other side's
        other = [config.evader_speed] * n_p + [config.pursuer_speed] * (c - n_p)
        self._opp_speed = np.tile(np.array(other), (n, 1))
        self._oxc = np.repeat(self.offset[:, :1], c, axis=1)  # each car's arena offset
        self._oyc = np.repeat(self.offset[:, 1:], c, axis=1)
        if config.target is not None:  # the targets in the space's frame, as Chipmunk's
            self._tx = self._oxc + config.target[0]
            self._ty = self._oyc + config.target[1]
            reach = config.car_radius + config.target_radius
            self._reach2 = reach * reach

    # ---- state in and out ---------------------------------------------------------------
    def poses(self) -> np.ndarray:
        """The cars' poses read back from pymunk, (n, cars, 3): x, y in the space's frame
        (the arena's plus ``offset``) and the body's angle (with ``pymunk_angles``; else the
        heading, which pymunk does not hold). A restarted arena's bodies reach its start (and
        its first move) at the next step."""

        xy = self.grid.read(pb.BodyFields.POSITION, 2)
        angle = self.grid.read(pb.BodyFields.ANGLE, 1)[..., 0] if self._angles else self.heading
        return np.stack([xy[..., 0], xy[..., 1], angle], axis=-1)

    def reset(
        self,
        starts: list[Start] | None = None,
        mask: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Restart the arenas of ``mask`` (default all) from ``starts`` (one per restarted
        arena, each ``{agent: (x, y, heading)}``) or from the seeded bulk sampler
        (``twocars.starts.sample_poses``)."""
        self.reset_poses(*reset_request(self.config, self.n, starts, mask, rng))

    def reset_poses(self, pose: np.ndarray, which: np.ndarray) -> None:
        """Restart arenas ``which`` (indices) with the cars at ``pose`` (k, cars, 3): x, y,
        heading in the arena frame."""
        which, pose = validate_poses(self.config, pose, which, self.n)
        if len(which) == 0:
            return
        x, y, heading = pose[..., 0], pose[..., 1], pose[..., 2]
        self.x[which], self.y[which], self.heading[which] = x, y, heading
        self._restarted[which] = True  # pymunk's bodies get there with the next step
        if not self._ready:
            self._started[which] = True
            self._ready = bool(self._started.all())
        self._start[which] = pose + self._start_offset[which]
        self._cos[which], self._sin[which] = np.cos(heading), np.sin(heading)
        self.turn[which] = 0.0
        self.alive[which] = True
        self.steps[which] = 0
        self._captures[which] = 0
        self._reached[which] = 0
        self.capture_point[which] = np.nan
        if self.n_cars > 2:
            self._assign()  # the other arenas keep their opponents
        if self._before is not None:  # the restarted arenas' distances only
            d0, t0 = self._before
            d0[which] = self._pair_distance(x, y, which)
            if t0 is not None:
                t0[which] = self._target_distance(x, y)

    def _jump(self) -> None:
        """Move the bodies of the arenas restarted since the last step to their starts with
        this step's velocities (in pymunk's records): (start - body) / dt more, so that the
        step lands on start + move within ulps (no call into pymunk per body)."""
        rows = np.flatnonzero(self._restarted)
        self._restarted[rows] = False
        body = [self._px[rows], self._py[rows]] + ([self._angle[rows]] if self._angles else [])
        start = self._start[rows, :, : len(body)]
        self._car_records[rows] += (start - np.stack(body, axis=-1)) * (1.0 / self.config.dt)

    def _assign(self) -> None:
        """Each car's opponent (``twocars.rules.assign``)."""
        rules.assign(self.x, self.y, self.alive, self.n_p, self.opponent)

    def _opponents(self, values: np.ndarray, rows: Any = slice(None)) -> np.ndarray:
        """Each car's opponent's entry of ``values`` (arenas ``rows``, cars), contiguous."""
        if self.n_cars == 2:  # the other column: two column copies (1.7x cheaper than a take)
            other = np.empty_like(values)
            other[:, 0], other[:, 1] = values[:, 1], values[:, 0]
            return other
        return np.take_along_axis(values, self.opponent[rows], 1)

    def over(self) -> np.ndarray:
        """The arenas whose game is over (no car playing), (n,) bool."""
        return ~rules.any_car(self.alive)

    def observe(self, which: np.ndarray | None = None) -> np.ndarray:
        """Every car's observation, shape (n, cars, SIZE), float32 (``twocars.observation``);
        with ``which`` (arena indices) only those arenas', (len(which), cars, SIZE)."""
        return _pack(self._kernel(slice(None) if which is None else np.asarray(which)))

    # ---- pymunk's part alone (benchmarks.perf: the ceiling the physics sets) -------------
    def stop_cars(self) -> None:
        """Give every car zero velocity in pymunk's records (the game's state is left)."""
        self._car_records[:] = 0.0

    def step_physics(self) -> None:
        """pymunk's part of a step alone: the records written and one ``space.step``."""
        self.grid.step(self.config.dt)

    # ---- one joint step of every arena --------------------------------------------------
    def step(self, steering: np.ndarray, max_cycles: int | None = None):
        """Move every live car (``steering`` of shape (n, cars), clipped to [-1, 1]; NaN is an
        error) for one dt. Returns (obs, rewards, terminated, truncated, outcome) arrays of
        shape (n, cars); ``outcome`` codes are ``OUTCOMES`` (0: still playing)."""
        cfg = self.config
        if not self._ready:
            never = np.flatnonzero(~self._started)
            raise RuntimeError(
                f"step() before reset(): arenas {never[:5].tolist()}{'...' * (len(never) > 5)} "
                "have no game yet; call reset() first"
            )
        steering = np.asarray(steering, dtype=np.float64)
        if steering.shape != self.x.shape:
            raise ValueError(f"steering must have shape {self.x.shape}, got {steering.shape}")
        if not np.isfinite(steering).all():
            bad = np.argwhere(~np.isfinite(steering))[0]
            raise ValueError(f"steering of arena {bad[0]}, {cfg.agents[bad[1]]} is not finite")
        playing = self.alive.copy()
        if self._before is None:  # distances to the opponents before the step
            self._before = (
                self._pair_distance(self.x, self.y),
                self._target_distance(self.x, self.y),
            )
        d0, t0 = self._before
        dt = cfg.dt
        w = self._max_turn * np.clip(steering, -1.0, 1.0)  # Eqs 19-20
        w *= playing  # cars out of the game stand still
        half = (0.5 * dt) * w
        cos_h, sin_h, sinc = half_turn(half, self._series)
        v = self._speed * sinc  # along the chord of the arc: exact for a constant steering
        v *= playing
        # the chord's heading (mid-arc) and the new heading, by angle addition (no np.cos)
        cos, sin = self._cos, self._sin
        cos_c = cos * cos_h - sin * sin_h
        sin_c = sin * cos_h + cos * sin_h
        rec = self._car_records  # the velocities go straight into pymunk's records
        vx = np.multiply(v, cos_c, out=rec[..., 0])
        vy = np.multiply(v, sin_c, out=rec[..., 1])
        if self._angles:
            rec[..., 2] = w
        if self._restarted.any():
            self._jump()
        self.grid.step(dt)  # the physics: one space.step for every arena
        # pymunk's kinematic integration, mirrored: p + v dt (angle + w dt)
        self._px += vx * dt
        self._py += vy * dt
        self.x = self._px - self._oxc
        self.y = self._py - self._oyc
        if self._angles:
            self._angle += rec[..., 2] * dt
            self.heading = self._angle.copy()
        else:  # the same operation, on numpy's own headings
            self.heading += w * dt
        self._cos = cos_c * cos_h - sin_c * sin_h
        self._sin = sin_c * cos_h + cos_c * sin_h
        self.turn = w
        self.steps += rules.any_car(playing)
        values = self._kernel()  # after the move, before the contacts (only turn may change)
        # step rewards: Eqs 43-45 for pursuers, progress for evaders (the same opponents)
        # (computed for every car, kept for each side: whole arrays are cheaper than columns)
        d1, t1 = values[_D], None if cfg.target is None else values[_TD]
        change = d1 - d0
        pursuer = reinforcement(d1, change / dt, self._c, cfg.capture_radius, self._far, xp=np)
        evader = evader_progress(change, None if t1 is None else t1 - t0, cfg)
        rewards = np.where(playing, np.where(self._pursuer, pursuer, evader), 0.0)
        if cfg.step_reward_weight != 1.0:  # the terminal terms come after, unweighted
            rewards *= cfg.step_reward_weight
        outcome = np.zeros(self.x.shape, dtype=np.int64)
        out = self._resolve(playing, outcome, rewards)
        self._end(out, outcome, rewards, max_cycles)
        terminated = playing & (outcome > 0) & (outcome != TIME_OUT)
        truncated = playing & (outcome == TIME_OUT)
        if self.n_cars > 2:  # new opponents: observe them (the cars out no longer turn)
            self._assign()
            values = self._kernel()
        elif len(out):  # a car put out of the game this step stops turning
            eps_dot, los_rate = values[_EPS_DOT].reshape(-1), values[_LOS_RATE].reshape(-1)
            eps_dot[out] = np.clip(-los_rate[out], -self._rate_max, self._rate_max)
        # the next step's distances before it: to the opponents just observed
        self._before = (values[_D], None if cfg.target is None else values[_TD])
        return _pack(values), rewards, terminated, truncated, outcome

    def _end(
        self, out: np.ndarray, outcome: np.ndarray, rewards: np.ndarray, max_cycles: int | None
    ) -> None:
        """Games decided this step (no opponent left: only where a car went ``out``, flat
        indices) and timed out: outcomes of the cars still in them, and the game over."""
        if len(out):  # few arenas per step: work on their rows only
            hit = np.zeros(self.n, dtype=bool)
            hit[out // self.n_cars] = True
            rows = np.flatnonzero(hit)  # the arenas where a car went out, once each
            rules.decide(self.config, self.alive, rows, self._captures, self._reached, outcome)
        limit = self.config.max_cycles if max_cycles is None else max_cycles
        rules.time_out(self.config, self.steps, limit, self.alive, outcome, rewards)

    def _kernel(self, rows: Any = slice(None)) -> list[np.ndarray]:
        """The observation kernel's entries (float64, (arenas, cars) each) of ``rows``. The
        headings go in unwrapped (the kernel wraps every angle it returns)."""
        x, y, heading = self.x[rows], self.y[rows], self.heading[rows]
        cos, sin = self._cos[rows], self._sin[rows]

        def opp(values: np.ndarray) -> np.ndarray:
            return self._opponents(values, rows)

        return list(relative(
            x, y, heading, self._speed[rows], self.turn[rows], opp(x), opp(y), opp(heading),
            self._opp_speed[rows], self.config.target, self._rate_max, self.config.car_radius,
            xp=ARRAY, trig=(cos, sin, opp(cos), opp(sin)), opponents=opp,
        ))  # fmt: skip

    def _pair_distance(self, x: np.ndarray, y: np.ndarray, rows: Any = slice(None)) -> np.ndarray:
        """Each car's distance to its current opponent, (arenas, cars), for the cars of arenas
        ``rows`` at ``x``, ``y``: the kernel's own norm, so that it matches its distances."""
        return ARRAY.hypot(self._opponents(x, rows) - x, self._opponents(y, rows) - y)

    def _target_distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """Each car's distance to the target (None without one)."""
        if self.config.target is None:
            return None
        tx, ty = self.config.target
        return ARRAY.hypot(tx - x, ty - y)  # the kernel's own norm

    def _on_target(self, playing: np.ndarray) -> np.ndarray:
        """Flat indices of the playing evaders on their target after this step: Chipmunk's
        circle-circle test (squared distance of the centres below the squared sum of the
        radii) on pymunk's positions."""
        dx = self._px - self._tx
        dy = self._py - self._ty
        return np.flatnonzero((dx * dx + dy * dy < self._reach2) & playing & ~self._pursuer)

    def _resolve(self, playing: np.ndarray, outcome: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        """This step's contacts (pymunk's car pairs, the targets and walls as arrays) through
        the rules (``twocars.rules.settle``). Returns the flat indices of the cars put out of
        the game, which stop."""
        on_target = rules.NO_CARS if self.config.target is None else self._on_target(playing)
        x0, y0, x1, y1 = self._bounds
        x, y = self.x, self.y
        outside = np.flatnonzero((x < x0) | (x > x1) | (y < y0) | (y > y1))
        cars = rules.settle(
            self.config, playing, self.grid.contacts(), on_target, outside, rewards, outcome,
            self._captures, self._reached,
        )  # fmt: skip
        caught = cars[outcome.reshape(-1)[cars] == CAPTURED]  # ascending, as the single env's
        if len(caught):  # the interception points (the last evader's, of several at once)
            flat_x, flat_y = self.x.reshape(-1), self.y.reshape(-1)
            self.capture_point[caught // self.n_cars] = np.stack(
                [flat_x[caught], flat_y[caught]], axis=1
            )
        self.alive.reshape(-1)[cars] = False  # out of the game, like Arena.remove
        self.turn.reshape(-1)[cars] = 0.0
        return cars


def _pack(values: list[np.ndarray]) -> np.ndarray:
    """The kernel's entries as observations (arenas, cars, SIZE), float32."""
    return np.stack(values, axis=-1, dtype=np.float32, casting="same_kind")
