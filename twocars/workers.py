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
import math
import multiprocessing as mp
import time
import traceback
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from twocars.batch import BatchGame
from twocars.config import GameConfig, is_integer
from twocars.observation import SIZE
from twocars.starts import Start, reset_request, validate_poses

# the shared arrays: name -> (shape after (n,), dtype)
_FIELDS: dict[str, tuple[tuple[str | int, ...], Any]] = {
    "steering": (("cars",), np.float64),
    "obs": (("cars", SIZE), np.float32),
    "rewards": (("cars",), np.float64),
    "terminated": (("cars",), np.bool_),
    "truncated": (("cars",), np.bool_),
    "outcome": (("cars",), np.int64),
    "pose": (("cars", 3), np.float64),  # restarts waiting for the next step
    "restart": ((), np.bool_),
    "over": ((), np.bool_),
    "x": (("cars",), np.float64),
    "y": (("cars",), np.float64),
    "heading": (("cars",), np.float64),
    "alive": (("cars",), np.bool_),
    "steps": ((), np.int64),
}
_STATE = ("x", "y", "heading", "alive", "steps")  # copied out after each step
_COMMANDS = ("step", "observe", "state", "close")
# the control block (int64): the command's number, its code and argument; then per worker
# the number of the last command it finished (negative: it failed) and whether it sleeps
_SEQ, _CODE, _ARG, _HEAD = 0, 1, 2, 3
SPIN = 0.002
"""Seconds a worker watches the control block after a command before it sleeps."""
_START_METHOD = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
"""Fork where there is one (no re-import of the caller's main module); elsewhere, spawn:
then the script that makes the game needs the ``if __name__ == "__main__":`` guard."""


class _Shared:
    """The arrays of ``_FIELDS`` for ``n`` arenas in one shared-memory block."""

    def __init__(self, n: int, cars: int, name: str | None = None) -> None:
        layout: dict[str, tuple[int, tuple[int, ...], Any]] = {}
        size = 0
        for field, (tail, dtype) in _FIELDS.items():
            shape = (n, *(cars if d == "cars" else int(d) for d in tail))
            nbytes = math.prod(shape) * np.dtype(dtype).itemsize
            layout[field] = (size, shape, dtype)
            size += -(-nbytes // 64) * 64  # each array on a cache line of its own
        self.memory = SharedMemory(name=name, create=name is None, size=max(size, 64))
        self.arrays = {
            field: np.ndarray(shape, dtype, buffer=self.memory.buf, offset=offset)
            for field, (offset, shape, dtype) in layout.items()
        }

    def rows(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        return {field: array[lo:hi] for field, array in self.arrays.items()}


class _Shard:
    """One shard's ``BatchGame`` and its rows of the shared arrays."""

    def __init__(self, config: GameConfig, lo: int, hi: int, n: int, arrays: dict) -> None:
        self.game = BatchGame(config, hi - lo, place=(lo, n))
        self.a = arrays

    def restart(self) -> None:
        a = self.a
        rows = np.flatnonzero(a["restart"])
        if len(rows):
            a["restart"][rows] = False
            self.game.reset_poses(a["pose"][rows], rows)
        self._publish()

    def step(self, max_cycles: int | None, obs: np.ndarray | None = None) -> None:
        """The shard's step, its outputs into its rows of the shared arrays (the
        observations into ``obs`` if given: this process's shard writes them straight into
        the array ``ShardedBatchGame.step`` returns)."""
        self.restart()
        a = self.a
        obs, rewards, terminated, truncated, outcome = self.game.step(
            a["steering"], max_cycles, obs_out=a["obs"] if obs is None else obs
        )
        a["rewards"][:], a["outcome"][:] = rewards, outcome
        a["terminated"][:], a["truncated"][:] = terminated, truncated
        self._publish()

    def observe(self) -> None:
        self.restart()
        self.a["obs"][:] = self.game.observe()

    def _publish(self) -> None:
        self.a["over"][:] = self.game.over()

    def state(self) -> None:
        self.restart()
        a, game = self.a, self.game
        for field in _STATE:
            a[field][:] = getattr(game, field)


def _serve(
    config: GameConfig,
    lo: int,
    hi: int,
    n: int,
    cars: int,
    names: tuple[str, str],
    k: int,
    spin: float,
    pipe: Connection,
) -> None:  # pragma: no cover - runs in the worker processes (tested through the game)
    shared, control = _Shared(n, cars, names[0]), SharedMemory(name=names[1])
    ctl = np.ndarray((_HEAD + 2 * k + 2,), np.int64, buffer=control.buf)
    done, asleep = _HEAD + 2 * k, _HEAD + 2 * k + 1
    try:
        shard = _Shard(config, lo, hi, n, shared.rows(lo, hi))
        pipe.send(("ok", None))
        last = 0
        while True:
            seq = _next_command(ctl, last, asleep, spin, pipe)
            if seq is None:  # the game's process is gone
                return
            last = seq
            command, arg = _COMMANDS[int(ctl[_CODE])], int(ctl[_ARG])
            if command == "close":
                return
            try:
                if command == "step":
                    shard.step(None if arg < 0 else arg)
                else:
                    getattr(shard, command)()
                ctl[done] = seq
            except Exception:  # sent back, raised in the game's process
                pipe.send(("error", traceback.format_exc()))
                ctl[done] = -seq
    except Exception:  # the shard could not be made: sent back
        pipe.send(("error", traceback.format_exc()))
    finally:
        del ctl
        shared.memory.close()
        control.close()


def _next_command(
    ctl: np.ndarray, last: int, asleep: int, spin: float, pipe: Connection
) -> int | None:  # pragma: no cover - runs in the worker processes
    """Wait for a command after number ``last``: watch the control block for ``spin``
    seconds, then sleep on the pipe (the game's process wakes a sleeping worker). None if
    the game's process is gone."""
    start = time.perf_counter()
    while ctl[_SEQ] == last:
        if time.perf_counter() - start < spin:
            continue
        ctl[asleep] = 1
        if ctl[_SEQ] == last:  # no command came in between: sleep
            try:
                pipe.recv_bytes()  # a wake-up (perhaps an old one: then watch again)
            except EOFError:
                return None
        ctl[asleep] = 0
        start = time.perf_counter()
    return int(ctl[_SEQ])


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
        self._shared = _Shared(n, self.n_cars)
        self._a = self._shared.arrays
        self._control = SharedMemory(create=True, size=8 * (_HEAD + 2 * workers))
        self._ctl = np.ndarray((_HEAD + 2 * workers,), np.int64, buffer=self._control.buf)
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
                proc = context.Process(target=_serve, args=args, daemon=True)
                proc.start()
                theirs.close()
                self._pipes.append(mine)
                self._procs.append(proc)
            lo, hi = self._bounds[0]
            self._own = _Shard(config, lo, hi, n, self._shared.rows(lo, hi))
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
        self._a["steering"][:] = steering
        a, (lo, hi) = self._a, self._bounds[0]
        obs = np.empty_like(a["obs"])
        self._call("step", max_cycles, obs[lo:hi])  # this shard's rows written in place
        obs[hi:] = a["obs"][hi:]
        return (
            obs, a["rewards"].copy(), a["terminated"].copy(), a["truncated"].copy(),
            a["outcome"].copy(),
        )  # fmt: skip

    def observe(self) -> np.ndarray:
        """Every car's observation (n, cars, SIZE), float32, as ``BatchGame.observe()``."""
        self._call("observe")
        return self._a["obs"].copy()

    def over(self) -> np.ndarray:
        """The arenas whose game is over (n,) bool (as of the last step or observation)."""
        self._check_open()
        return self._a["over"].copy()

    def __getattr__(self, name: str) -> np.ndarray:
        if name in _STATE and "_a" in self.__dict__:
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
        ctl[_CODE] = _COMMANDS.index(command)
        ctl[_ARG] = -1 if not args or args[0] is None else int(args[0])  # max_cycles
        ctl[_SEQ] += 1  # the command, seen by the workers (written last)
        for k, pipe in enumerate(self._pipes):
            if ctl[_HEAD + 2 * k + 1]:  # asleep: wake it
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
        ctl, seq, failed = self._ctl, int(self._ctl[_SEQ]), []
        for k, (pipe, proc) in enumerate(zip(self._pipes, self._procs, strict=True)):
            done, checks = _HEAD + 2 * k, 0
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
            self._ctl[_CODE] = _COMMANDS.index("close")
            self._ctl[_SEQ] += 1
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
