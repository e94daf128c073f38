"""Batched arenas on every core: ``n`` arenas split into shards, one ``BatchGame`` each, the
first in this process and the others in worker processes, their arrays in shared memory.

Each shard is a slice of the one grid (``BatchGame(place=...)``): its arenas lie where they
would in a single ``BatchGame`` of ``n``, so every number is the same and the games are bit
for bit those of one core (tested). Games are independent, so a step is each shard's step
at once: this process writes the steering into shared memory, tells the workers, steps its
own shard and waits for theirs. Restarts (``reset_poses``) are kept in shared memory and
applied by each shard just before its next step or observation, with no message of their
own.

Commands and replies go through a shared control block, which a worker watches (spinning)
for ``spin`` seconds after a command before it sleeps on its pipe: a message through a pipe
costs 35 us each way on a 2-core VM (measured), a twentieth of a shard's step at 4096
arenas. Steps taken back to back meet no wake-up; an idle worker costs no CPU.

    game = ShardedBatchGame(config, 4096, workers=2)
    game.reset_poses(poses, np.arange(4096))
    obs, rewards, terminated, truncated, outcome = game.step(steering)
    game.close()  # or: with ShardedBatchGame(...) as game:

A worker that fails raises its error here, naming the shard; workers end with this process
(they are daemons, and a worker whose pipe closes exits).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from twocars.config import GameConfig, is_integer
from twocars.shards import (
    ARG,
    CODE,
    COMMANDS,
    HEAD,
    OUTPUTS,
    SEQ,
    STATE,
    Shard,
    SharedArrays,
    serve,
)
from twocars.starts import Start, reset_request, validate_poses

SPIN = 0.002
"""Seconds a worker watches the control block after a command before it sleeps."""
_START_METHOD = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
"""Fork where there is one (no re-import of the caller's main module); elsewhere, spawn:
then the script that makes the game needs the ``if __name__ == "__main__":`` guard."""


class ShardedBatchGame:
    """``n`` batched arenas of ``config`` (``twocars.batch.BatchGame``'s game and arrays)
    split over ``workers`` processes, this one included. ``step``, ``reset``,
    ``reset_poses``, ``observe`` and ``over`` are ``BatchGame``'s; ``x``, ``y``,
    ``heading``, ``alive`` and ``steps`` are copies of its arrays (the restarts given so far
    applied). Use it as a context manager, or call ``close()``."""

    def __init__(self, config: GameConfig, n: int, *, workers: int = 2, spin: float = SPIN) -> None:
        """``spin``: seconds a worker watches for the next command before it sleeps
        (``SPIN``; 0: sleep at once, a wake-up per command)."""
        if not is_integer(workers) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if not spin >= 0:
            raise ValueError(f"spin must be a number of seconds >= 0, got {spin!r}")
        if not is_integer(n) or n < 1:
            raise ValueError(f"the number of arenas must be an integer >= 1, got {n!r}")
        n, workers = int(n), min(int(workers), int(n))
        self.config, self.n = config, n
        self.n_p, self.n_cars = config.n_pursuers, config.n_pursuers + config.n_evaders
        bounds = np.linspace(0, n, workers + 1).round().astype(int)
        self._bounds = list(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))
        self._shared = SharedArrays(n, self.n_cars)
        self._a = self._shared.arrays
        self._control = SharedMemory(create=True, size=8 * (HEAD + 2 * workers))
        self._ctl = np.ndarray((HEAD + 2 * workers,), np.int64, buffer=self._control.buf)
        self._ctl[:] = 0
        self._pipes: list[Connection] = []
        self._procs: list[Any] = []
        self._closed = False
        try:
            context: Any = mp.get_context(_START_METHOD)
            names = (self._shared.memory.name, self._control.name)
            for k, (lo, hi) in enumerate(self._bounds[1:]):
                mine, theirs = context.Pipe()
                args = (config, lo, hi, n, self.n_cars, names, k, float(spin), theirs)
                proc = context.Process(target=serve, args=args, daemon=True)
                proc.start()
                theirs.close()
                self._pipes.append(mine)
                self._procs.append(proc)
            lo, hi = self._bounds[0]
            self._own = Shard(config, lo, hi, n, self._shared.rows(lo, hi))
            self._wait_started()
        except BaseException:
            self.close()
            raise

    # ---- BatchGame's interface ------------------------------------------------------------
    def reset(
        self,
        starts: list[Start] | None = None,
        mask: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """``BatchGame.reset``: the poses drawn (or checked) here, as one ``BatchGame`` would."""
        self.reset_poses(*reset_request(self.config, self.n, starts, mask, rng))

    def reset_poses(self, pose: np.ndarray, which: np.ndarray) -> None:
        """``BatchGame.reset_poses`` (checked here: compiled where numba is), applied by
        each shard at its next step or observation."""
        self._check_open()
        kernels = self._own.game._fused
        fine = kernels.checked(pose, which, self.n) if kernels is not None else None
        which, pose = fine or validate_poses(self.config, pose, which, self.n)
        a = self._a
        a["pose"][which], a["restart"][which], a["over"][which] = pose, True, False

    def step(self, steering: np.ndarray, max_cycles: int | None = None):
        """``BatchGame.step`` of every shard at once. Returns fresh arrays."""
        self._check_open()
        steering = np.asarray(steering, dtype=np.float64)
        if steering.shape != (self.n, self.n_cars):
            raise ValueError(
                f"steering must have shape {(self.n, self.n_cars)}, got {steering.shape}"
            )
        if not np.isfinite(steering).all():
            bad = np.argwhere(~np.isfinite(steering))[0]
            raise ValueError(
                f"steering of arena {bad[0]}, {self.config.agents[bad[1]]} is not finite"
            )
        a, (lo, hi) = self._a, self._bounds[0]
        a["steering"][hi:] = steering[hi:]  # the workers' rows: this shard reads its own
        obs = np.empty_like(a["obs"])
        outputs = tuple(np.empty_like(a[k]) for k in OUTPUTS)
        # this shard's rows written in place, while the workers step theirs
        self._call(
            "step", max_cycles, obs[lo:hi], steering[lo:hi], tuple(o[lo:hi] for o in outputs)
        )
        obs[hi:] = a["obs"][hi:]
        for out, k in zip(outputs, OUTPUTS, strict=True):
            out[hi:] = a[k][hi:]
        return (obs, *outputs)

    def observe(self) -> np.ndarray:
        """Every car's observation (n, cars, SIZE), float32, as ``BatchGame.observe()``."""
        self._call("observe")
        return self._a["obs"].copy()

    def over(self) -> np.ndarray:
        """The arenas whose game is over (n,) bool (as of the last step or observation)."""
        self._check_open()
        return self._a["over"].copy()

    def __getattr__(self, name: str) -> np.ndarray:
        if name in STATE and "_a" in self.__dict__:
            self._call("state")
            return self._a[name].copy()
        raise AttributeError(name)

    # ---- the workers --------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the game is closed")

    def _call(self, command: str, *args: Any) -> None:
        self._check_open()
        ctl = self._ctl
        ctl[CODE] = COMMANDS.index(command)
        ctl[ARG] = -1 if not args or args[0] is None else int(args[0])  # max_cycles
        ctl[SEQ] += 1  # the command, seen by the workers (written last)
        for k, pipe in enumerate(self._pipes):
            if ctl[HEAD + 2 * k + 1]:  # asleep: wake it
                pipe.send_bytes(b"")
        try:
            getattr(self._own, command)(*args)
        except Exception:  # the workers are waited for; this shard's error is raised
            with contextlib.suppress(RuntimeError):
                self._wait()
            raise
        self._wait()

    def _wait(self) -> None:
        """Wait for every worker to finish the current command; raise their errors."""
        ctl, seq, failed = self._ctl, int(self._ctl[SEQ]), []
        for k, (pipe, proc) in enumerate(zip(self._pipes, self._procs, strict=True)):
            done, checks = HEAD + 2 * k, 0
            while abs(int(ctl[done])) != seq:
                checks += 1
                if checks % 4096 == 0 and not proc.is_alive():
                    failed.append(f"the worker of shard {k + 1} died")
                    break
            else:
                if ctl[done] < 0:
                    lo, hi = self._bounds[k + 1]
                    detail = pipe.recv()[1] if pipe.poll(5.0) else "(no report)"
                    failed.append(f"shard {k + 1} (arenas {lo}-{hi - 1}) failed:\n{detail}")
        self._raise(failed)

    def _wait_started(self) -> None:
        """Wait for the workers' shards to be made (a message each)."""
        failed = []
        for k, pipe in enumerate(self._pipes, start=1):
            try:
                status, detail = pipe.recv()
            except EOFError:
                failed.append(f"the worker of shard {k} died")
                continue
            if status != "ok":
                lo, hi = self._bounds[k]
                failed.append(f"shard {k} (arenas {lo}-{hi - 1}) failed:\n{detail}")
        self._raise(failed)

    def _raise(self, failed: list[str]) -> None:
        if failed:
            if any("died" in f for f in failed):
                self.close()
            raise RuntimeError("\n".join(failed))

    def close(self) -> None:
        """End the workers and free the shared memory (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if "_ctl" in self.__dict__:
            self._ctl[CODE] = COMMANDS.index("close")
            self._ctl[SEQ] += 1
        for pipe in self._pipes:
            with contextlib.suppress(OSError, ValueError):  # a worker already gone
                pipe.send_bytes(b"")  # a sleeping worker wakes to the command
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        for pipe in self._pipes:
            pipe.close()
        self.__dict__.pop("_own", None)  # its views of the shared memory
        self._a = {}
        self._shared.arrays = {}
        self._shared.memory.close()
        self._shared.memory.unlink()
        if "_control" in self.__dict__:
            del self._ctl
            self._control.close()
            self._control.unlink()

    def __enter__(self) -> ShardedBatchGame:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter exit, modules may be gone
            self.close()
