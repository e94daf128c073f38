"""One shard of ``twocars.workers.ShardedBatchGame``: its arrays in shared memory, its
``BatchGame``, and the loop a worker process runs on it (commands through a shared control
block, each worker watching it for ``spin`` seconds after a command before it sleeps on its
pipe)."""

from __future__ import annotations

import math
import time
import traceback
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from twocars.batch import BatchGame
from twocars.config import GameConfig
from twocars.observation import SIZE

# the shared arrays: name -> (shape after (n,), dtype)
FIELDS: dict[str, tuple[tuple[str | int, ...], Any]] = {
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
STATE = ("x", "y", "heading", "alive", "steps")  # copied out after each step
OUTPUTS = ("rewards", "terminated", "truncated", "outcome")  # a step's, besides obs
COMMANDS = ("step", "observe", "state", "close")
# the control block (int64): the command's number, its code and argument; then per worker
# the number of the last command it finished (negative: it failed) and whether it sleeps
SEQ, CODE, ARG, HEAD = 0, 1, 2, 3


class SharedArrays:
    """The arrays of ``FIELDS`` for ``n`` arenas in one shared-memory block."""

    def __init__(self, n: int, cars: int, name: str | None = None) -> None:
        layout: dict[str, tuple[int, tuple[int, ...], Any]] = {}
        size = 0
        for field, (tail, dtype) in FIELDS.items():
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


class Shard:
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

    def step(
        self,
        max_cycles: int | None,
        obs: np.ndarray | None = None,
        steering: np.ndarray | None = None,
        outputs: tuple[np.ndarray, ...] | None = None,
    ) -> None:
        """The shard's step, its outputs into its rows of the shared arrays; or, for this
        process's shard, its ``steering`` read from the caller's array and its outputs
        written straight into the rows of the arrays ``ShardedBatchGame.step`` returns
        (``obs`` and ``outputs``: rewards, terminated, truncated, outcome)."""
        self.restart()
        a = self.a
        obs, rewards, terminated, truncated, outcome = self.game.step(
            a["steering"] if steering is None else steering,
            max_cycles,
            obs_out=a["obs"] if obs is None else obs,
        )
        if outputs is None:
            outputs = a["rewards"], a["terminated"], a["truncated"], a["outcome"]
        for out, value in zip(outputs, (rewards, terminated, truncated, outcome), strict=True):
            out[:] = value
        self._publish()

    def observe(self) -> None:
        self.restart()
        self.a["obs"][:] = self.game.observe()

    def _publish(self) -> None:
        self.a["over"][:] = self.game.over()

    def state(self) -> None:
        self.restart()
        a, game = self.a, self.game
        for field in STATE:
            a[field][:] = getattr(game, field)


def serve(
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
    shared, control = SharedArrays(n, cars, names[0]), SharedMemory(name=names[1])
    ctl = np.ndarray((HEAD + 2 * k + 2,), np.int64, buffer=control.buf)
    done, asleep = HEAD + 2 * k, HEAD + 2 * k + 1
    try:
        shard = Shard(config, lo, hi, n, shared.rows(lo, hi))
        pipe.send(("ok", None))
        last = 0
        while True:
            seq = _next_command(ctl, last, asleep, spin, pipe)
            if seq is None:  # the game's process is gone
                return
            last = seq
            command, arg = COMMANDS[int(ctl[CODE])], int(ctl[ARG])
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
    while ctl[SEQ] == last:
        if time.perf_counter() - start < spin:
            continue
        ctl[asleep] = 1
        if ctl[SEQ] == last:  # no command came in between: sleep
            try:
                pipe.recv_bytes()  # a wake-up (perhaps an old one: then watch again)
            except EOFError:
                return None
        ctl[asleep] = 0
        start = time.perf_counter()
    return int(ctl[SEQ])
