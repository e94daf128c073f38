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
same observation kernel (``twocars.observation.relative``, run once per step: its distances
serve the rewards), rewards (``twocars.rewards``) and rules. The step's arithmetic is
``twocars.batch_fused``'s (numba's kernels, ``twocars.fused``) where numba is installed,
else ``twocars.batch_numpy``'s (whole numpy arrays); the two play the same games bit for
bit (tested). The static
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

import numpy as np
import pymunk.batch as pb

from twocars import batch_numpy, fused, rules
from twocars.batch_fused import Kernels
from twocars.config import GameConfig, is_integer
from twocars.grid import MEMORY_LIMIT, CarSpace, bytes_needed
from twocars.observation import SIZE, index, rate_bound
from twocars.outcomes import CAPTURED, TIME_OUT
from twocars.rewards import closing_speed, reinforcement_far
from twocars.series import series
from twocars.starts import Start, reset_request, validate_poses

_D, _TD, _EPS_DOT, _LOS_RATE = (
    int(k) for k in index("distance", "target_distance", "eps_dot", "los_rate")
)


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
        compiled: bool | None = None,
    ) -> None:
        """``n`` arenas of ``config``. ``pymunk_angles``: give pymunk the headings too (off:
        a disc's contacts do not depend on its angle, which costs Chipmunk a sin and a cos
        per body per step, 12% of the step at 4096 arenas, measured; the game is the same,
        tested). ``hash_count``: pymunk's spatial hash size per arena. ``place``: (first,
        total) for a shard of a larger grid (``twocars.workers``). ``compiled``: the step's
        arithmetic by ``twocars.fused``'s numba kernels (default: where numba is installed)
        or by numpy (False). With many arenas, call ``twocars.malloc.keep_freed_memory()``
        once (process-wide)."""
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
        self._body = np.zeros((3, n, c))
        self._px, self._py, self._angle = self._body  # views: the kernels take them as one
        self._px[:] = self.offset[:, :1] + (x0 + 1.0)
        self._py[:] = self.offset[:, 1:] + (y0 + 1.0)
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
        if compiled and not fused.AVAILABLE:
            raise ValueError("compiled=True needs numba: pip install 'twocars[fast]'")
        # the kernels take the Taylor series only (half turns above SERIES: numpy's np.cos)
        self.compiled = (fused.ENABLED if compiled is None else compiled) and bool(self._series)
        """The step's arithmetic: ``twocars.batch_fused`` (numba) or ``twocars.batch_numpy``."""
        # per-car constants as whole (n, cars) arrays: numpy broadcasts a (cars,) row slowly
        self._speed, self._max_turn = np.tile(self.speed, (n, 1)), np.tile(self.max_turn, (n, 1))
        self._pursuer = np.tile(np.arange(c) < n_p, (n, 1))
        # every opponent is of the other side: its speed is the other side's
        other = [config.evader_speed] * n_p + [config.pursuer_speed] * (c - n_p)
        self._opp_speed = np.tile(np.array(other), (n, 1))
        self._car_offset = np.zeros((2, n, c))  # each car's arena's offset
        self._oxc, self._oyc = self._car_offset
        self._oxc[:], self._oyc[:] = self.offset[:, :1], self.offset[:, 1:]
        if config.target is not None:  # the targets in the space's frame, as Chipmunk's
            self._tx = self._oxc + config.target[0]
            self._ty = self._oyc + config.target[1]
            reach = config.car_radius + config.target_radius
            self._reach2 = reach * reach
        self._arenas = np.arange(n)  # observe(which): indices checked (and masks taken) by numpy
        self._fused = Kernels(self) if self.compiled else None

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
        if self._fused is not None and self._fused.restart(pose, which):
            return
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
            d0[which] = batch_numpy.pair_distance(self, x, y, which)
            if t0 is not None:
                t0[which] = batch_numpy.target_distance(self, x, y)

    def _assign(self) -> None:
        """Each car's opponent (``twocars.rules.assign``)."""
        rules.assign(self.x, self.y, self.alive, self.n_p, self.opponent)

    def over(self) -> np.ndarray:
        """The arenas whose game is over (no car playing), (n,) bool."""
        return ~rules.any_car(self.alive)

    def observe(self, which: np.ndarray | None = None) -> np.ndarray:
        """Every car's observation, shape (n, cars, SIZE), float32 (``twocars.observation``);
        with ``which`` (arena indices, or a mask) only those arenas', (len(which), cars, SIZE)."""
        rows = self._arenas if which is None else self._arenas[np.asarray(which)]  # checked
        if self._fused is not None:
            return self._fused.observe(rows)[0]
        values = batch_numpy.kernel(self, slice(None) if which is None else rows)
        return batch_numpy.pack(values)

    # ---- pymunk's part alone (benchmarks.perf: the ceiling the physics sets) -------------
    def stop_cars(self) -> None:
        """Give every car zero velocity in pymunk's records (the game's state is left)."""
        self._car_records[:] = 0.0

    def step_physics(self) -> None:
        """pymunk's part of a step alone: the records written and one ``space.step``."""
        self.grid.step(self.config.dt)

    # ---- one joint step of every arena --------------------------------------------------
    def step(
        self,
        steering: np.ndarray,
        max_cycles: int | None = None,
        obs_out: np.ndarray | None = None,
    ):
        """Move every live car (``steering`` of shape (n, cars), clipped to [-1, 1]; NaN is an
        error) for one dt. Returns (obs, rewards, terminated, truncated, outcome) arrays of
        shape (n, cars); ``outcome`` codes are ``OUTCOMES`` (0: still playing). ``obs_out``:
        a float32 (n, cars, SIZE) array the observations go into (and are returned in)."""
        cfg = self.config
        if not self._ready:
            never = np.flatnonzero(~self._started)
            raise RuntimeError(
                f"step() before reset(): arenas {never[:5].tolist()}{'...' * (len(never) > 5)} "
                "have no game yet; call reset() first"
            )
        steering = np.ascontiguousarray(steering, dtype=np.float64)
        if steering.shape != self.x.shape:
            raise ValueError(f"steering must have shape {self.x.shape}, got {steering.shape}")
        if self._fused is None and not np.isfinite(steering).all():  # else: in the kernel
            self._not_finite(int(np.flatnonzero(~np.isfinite(steering))[0]))
        playing = self.alive.copy()
        if self._before is None:  # distances to the opponents before the step
            self._before = (
                batch_numpy.pair_distance(self, self.x, self.y),
                batch_numpy.target_distance(self, self.x, self.y),
            )
        limit = cfg.max_cycles if max_cycles is None else max_cycles
        if self._fused is not None:
            obs, d1, t1, rewards, outside, on_target = self._fused.advance(
                steering, playing, obs_out
            )
            outcome, out, terminated, truncated = self._fused.resolve(
                playing, rewards, outside, on_target, limit
            )
        else:
            values, rewards, outside, on_target = batch_numpy.advance(self, steering, playing)
            d1, t1 = values[_D], None if cfg.target is None else values[_TD]
            self.steps += rules.any_car(playing)  # (compiled: counted by fused.move)
            outcome = np.zeros(self.x.shape, dtype=np.int64)
            out = self._resolve(playing, outcome, rewards, outside, on_target)
            self._end(out, outcome, rewards, limit)
            terminated = playing & (outcome > 0) & (outcome != TIME_OUT)
            truncated = playing & (outcome == TIME_OUT)
        if self.n_cars > 2:  # new opponents: observe them (the cars out no longer turn)
            self._assign()
            if self._fused is not None:
                obs, d1, t1 = self._fused.observe(self._arenas, d1, np.empty(d1.shape))
            else:
                values = batch_numpy.kernel(self)
                d1, t1 = values[_D], None if cfg.target is None else values[_TD]
        elif len(out):  # a car put out of the game this step stops turning
            if self._fused is not None:  # eps_dot = clip(-los_rate): within the clip
                flat = obs.reshape(-1, SIZE)
                flat[out, _EPS_DOT] = -flat[out, _LOS_RATE]
            else:
                eps_dot, los_rate = values[_EPS_DOT].reshape(-1), values[_LOS_RATE].reshape(-1)
                eps_dot[out] = np.clip(-los_rate[out], -self._rate_max, self._rate_max)
        # the next step's distances before it: to the opponents just observed
        self._before = (d1, t1)
        if self._fused is None:
            obs = batch_numpy.pack(values)
        if obs_out is not None and obs is not obs_out:
            obs_out[:] = obs
            obs = obs_out
        return obs, rewards, terminated, truncated, outcome

    def _not_finite(self, flat: int) -> None:
        a, i = divmod(flat, self.n_cars)
        raise ValueError(f"steering of arena {a}, {self.config.agents[i]} is not finite")

    def _end(self, out: np.ndarray, outcome: np.ndarray, rewards: np.ndarray, limit: int) -> None:
        """Games decided this step (no opponent left: only where a car went ``out``, flat
        indices) and timed out (``limit`` steps): outcomes of the cars still in them, and the
        game over. (Compiled: ``twocars.fused.rules.resolve``.)"""
        if len(out):  # few arenas per step: work on their rows only
            hit = np.zeros(self.n, dtype=bool)
            hit[out // self.n_cars] = True
            rows = np.flatnonzero(hit)  # the arenas where a car went out, once each
            rules.decide(self.config, self.alive, rows, self._captures, self._reached, outcome)
        rules.time_out(self.config, self.steps, limit, self.alive, outcome, rewards)

    def _resolve(
        self,
        playing: np.ndarray,
        outcome: np.ndarray,
        rewards: np.ndarray,
        outside: np.ndarray,
        on_target: np.ndarray,
    ) -> np.ndarray:
        """This step's contacts (pymunk's car pairs, and the cars ``outside`` and the evaders
        ``on_target``, flat indices) through the rules (``twocars.rules.settle``). Returns
        the flat indices of the cars put out of the game, which stop."""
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
