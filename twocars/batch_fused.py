"""The batched step's arithmetic by ``twocars.fused``'s numba kernels: a few calls per step
where ``twocars.batch_numpy`` makes dozens of whole-array operations, with the same
numbers (tested bit for bit). ``BatchGame`` uses it where numba is installed."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from twocars import fused
from twocars.observation import SIZE

if TYPE_CHECKING:
    from twocars.batch import BatchGame


class Kernels:
    """The compiled step of one ``BatchGame``, with the kernels' buffers and constants."""

    def __init__(self, game: BatchGame) -> None:
        cfg, n, c = game.config, game.n, game.n_cars
        self.game = game
        self.series = tuple(fused.coefficients(k) for k in game._series or ())
        self.flat = np.zeros((2, n * c), dtype=np.intp)  # outside, on the target
        self.k = fused.constants(cfg, game._rate_max, game._c, game._far)
        self.args = np.zeros((6, n, c))  # the arctangents' arguments and values
        self.scratch = np.zeros((2, n, c))  # observe's distances, when not kept
        self.seen = np.zeros(n, dtype=bool)  # restart's scratch mask
        self.marked = np.zeros(n * c, dtype=bool)  # resolve's
        self.target = cfg.target is not None
        self.opp_speed = game._opp_speed[0].copy()  # per car of an arena

    def advance(
        self, steering: np.ndarray, playing: np.ndarray, obs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
        """``twocars.batch_numpy.advance`` by the kernels: (observations, into ``obs`` if
        given, distances to the opponents and to the target, rewards, cars outside, evaders
        on the target)."""
        g, target = self.game, self.target
        (d0, t0), dt = g._before or (None, None), g.config.dt
        rec, body = g._car_records, g._body
        bad = fused.move(
            steering, playing, g.max_turn, g.speed, g._cos, g._sin, *self.series, dt, rec,
            g.turn, g._restarted, g._start, body, g.steps,
        )  # fmt: skip
        if bad >= 0:
            g._not_finite(bad)
        g.grid.step(dt)  # the physics: one space.step for every arena
        shape = g.x.shape
        if obs is None or obs.shape != (g.n, g.n_cars, SIZE) or obs.dtype != np.float32:
            obs = np.empty((g.n, g.n_cars, SIZE), dtype=np.float32)
        d1, t1, rewards = np.empty(shape), np.empty(shape), np.empty(shape)
        outside, on_target = self.flat
        n_out, n_on = fused.after_physics(
            rec, *self.series, body, g._car_offset, g.x, g.y, g.heading, g._cos, g._sin,
            g.turn, g.speed, self.opp_speed, g.opponent, target, self.k, obs, d1, t1,
            self.args, d0, t0 if target else d0, playing, g.n_p, rewards, outside, on_target,
        )  # fmt: skip
        fused.bearings(g._arenas, g.heading, target, obs, self.args)
        t = t1 if target else None
        return obs, d1, t, rewards, outside[:n_out], on_target[:n_on]

    def resolve(
        self,
        playing: np.ndarray,
        rewards: np.ndarray,
        outside: np.ndarray,
        on_target: np.ndarray,
        limit: int,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The step's contacts and ends by ``twocars.fused.rules.resolve`` (``BatchGame``'s
        ``_resolve`` and ``_end`` by ``twocars.rules``): (outcome, the flat indices of the
        cars put out, terminated, truncated)."""
        g, cfg = self.game, self.game.config
        return fused.resolve(
            g.grid.contacts(), on_target, outside, playing, g.alive, g.turn, g.x, g.y,
            g.steps, limit, g._captures, g._reached, g.capture_point, rewards, g.n_p,
            cfg.capture_reward, cfg.loss_reward, cfg.target is None, self.marked,
        )  # fmt: skip

    def observe(
        self, rows: np.ndarray, d: np.ndarray | None = None, t: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The observation of arenas ``rows`` (float32), with every car's distances to its
        opponent and to the target (None without one) written into ``d``, ``t`` (default:
        scratch arrays, for an observation whose distances are not kept)."""
        g = self.game
        d = self.scratch[0] if d is None else d
        t = self.scratch[1] if t is None else t
        obs = np.empty((len(rows), g.n_cars, SIZE), dtype=np.float32)
        args = np.empty((6, len(rows), g.n_cars))
        fused.observe(
            rows, g.x, g.y, g.heading, g._cos, g._sin, g.speed, self.opp_speed, g.turn,
            g.opponent, self.target, self.k, obs, d, t, args,
        )  # fmt: skip
        fused.bearings(rows, g.heading, self.target, obs, args)
        return obs, d, t if self.target else None

    def checked(self, pose: Any, which: Any, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """``which`` and ``pose`` as arrays (``validate_poses``' order) if restarts of arenas
        ``which`` (of ``n``: a sharded game's, so the scratch mask may grow) at ``pose`` need
        no check or change more (``twocars.fused.poses_ok``); else None:
        ``twocars.starts.validate_poses`` says why, or wraps the headings."""
        which = np.asarray(which, dtype=np.intp)
        pose = np.asarray(pose, dtype=np.float64)
        if which.ndim != 1 or pose.shape != (len(which), self.game.n_cars, 3):
            return None
        if len(self.seen) < n:
            self.seen = np.zeros(n, dtype=bool)
        return (which, pose) if fused.poses_ok(which, pose, n, self.k, self.seen) else None

    def restart(self, pose: np.ndarray, which: np.ndarray) -> bool:
        """``BatchGame.reset_poses`` by ``twocars.fused.restart`` (1v1 games, poses that need
        no wrapping): whether it did; else ``reset_poses`` checks them and restarts."""
        g = self.game
        which = np.asarray(which, dtype=np.intp)
        pose = np.asarray(pose, dtype=np.float64)
        if g.n_cars != 2 or which.ndim != 1 or pose.shape != (len(which), 2, 3):
            return False
        if not g._ready or g._before is None:
            return False
        d0, t0 = g._before
        if not fused.restart(
            which, pose, g.offset, g.x, g.y, g.heading, g._start, g.turn,
            g.alive, g.steps, g._captures, g._reached, g.capture_point, g._restarted,
            self.seen, self.k, self.target, d0, t0 if t0 is not None else d0,
        ):  # fmt: skip
            return False
        heading = pose[..., 2]  # numpy's cos and sin, as the numpy path's
        g._cos[which], g._sin[which] = np.cos(heading), np.sin(heading)
        return True
