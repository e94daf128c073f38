"""Executing a sweep's runs: resuming finished ones, writing each record as it completes, on
local processes (which end with the sweep, even when it is killed), one process, or Ray."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from benchmarks.records import RecordError, read_record, run_key
from benchmarks.runner import EVAL_SEED, RunSpec, execute, start_set, trains
from benchmarks.scenarios import get_scenario
from benchmarks.start_sets import start_key
from twocars.io import write_json_atomic


def finished(spec: RunSpec, path: Path) -> dict[str, Any] | None:
    """The finished record of ``spec`` in ``path``, if there is one: valid (an invalid one is
    warned about, naming it, and redone), ok, and of the same run (the same key: what it
    computes, wherever its folder is)."""
    if not (path.exists() or path.is_symlink()):
        return None
    try:
        record = read_record(path)
    except RecordError as err:
        warnings.warn(f"invalid record {path}: {err}; running it again", stacklevel=2)
        return None
    if record["status"] != "ok" or record["run_id"] != spec.run_id:
        return None
    return record if run_key(record["spec"]) == spec.key else None


def _write_record(path: Path, record: dict[str, Any]) -> None:
    """Write a record; a directory in its place is set aside (renamed), with a warning."""
    if path.is_dir() and not path.is_symlink():
        aside = path.with_name(path.name + ".invalid")
        k = 1
        while aside.exists() or aside.is_symlink():
            aside = path.with_name(f"{path.name}.invalid{k}")
            k += 1
        path.rename(aside)
        warnings.warn(f"record {path} was a directory: moved to {aside}", stacklevel=2)
    write_json_atomic(path, record)


def sweep(
    runs: list[RunSpec],
    out: Path,
    resume: bool,
    executor: str,
    workers: int | None,
    address: str | None,
    progress: bool,
    resume_command: str | None = None,
    agents_dir: str = "",
) -> list[dict[str, Any]]:
    """Execute the runs not yet finished, writing each record as it completes; interrupted,
    it says how to resume (``resume_command``). ``agents_dir``: save the trained agents
    there (``benchmarks.runner.execute``)."""
    folder = out / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    done: dict[str, dict[str, Any]] = {}
    if resume:
        for spec in runs:
            record = finished(spec, folder / f"{spec.run_id}.json")
            if record is not None:
                done[spec.run_id] = record
    todo = [s for s in runs if s.run_id not in done]
    needed = [(s.scenario, "eval", EVAL_SEED, s.n_eval, s.cache) for s in todo] + [
        (s.scenario, "train", 1000 + s.seed, s.budget, s.cache)
        for s in todo
        if s.budget and s.track == "paper" and trains(s.agent, get_scenario(s.scenario))
    ]
    # one draw per cache file: scenarios of one game share their sets (start_key)
    unique = {(start_key(*args[:4]), args[4]): args for args in needed}
    starts = sorted(unique.values())
    bar = tqdm(total=len(starts) + len(todo), desc="benchmark", disable=not progress, initial=0)
    if done:
        bar.write(f"resuming: {len(done)} runs already finished")
    records = dict(done)
    t0 = time.perf_counter()
    try:
        for _ in _map(start_set, starts, executor, workers, address):  # shared start sets first
            bar.update()
        for record in _map(execute, [(s, agents_dir) for s in todo], executor, workers, address):
            _write_record(folder / f"{record['run_id']}.json", record)
            records[record["run_id"]] = record
            bar.set_postfix_str(f"{record['run_id']}: {record['status']}")
            if record["status"] != "ok":
                bar.write(f"run {record['run_id']} failed: {record.get('error')}")
            bar.update()
    except KeyboardInterrupt:
        bar.close()
        how = resume_command or f"python -m benchmarks.run --out {out} --resume"
        print(
            f"\ninterrupted: {len(records)} finished runs are kept in {folder}; resume with:\n"
            f"    {how}",
            file=sys.stderr,
        )
        raise
    bar.close()
    if progress:
        print(f"{len(todo)} runs in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return [records[s.run_id] for s in runs if s.run_id in records]


def _map(
    fn: Callable[..., Any],
    tasks: list[tuple],
    executor: str,
    workers: int | None,
    address: str | None,
):
    """Results of ``fn(*task)`` as they complete, on the chosen executor."""
    if not tasks:
        return
    if executor == "serial" or (executor == "process" and (workers == 1 or len(tasks) == 1)):
        for task in tasks:
            yield fn(*task)
    elif executor == "process":
        with ProcessPoolExecutor(
            max_workers=workers or os.cpu_count(),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        ) as pool:
            futures = [pool.submit(fn, *task) for task in tasks]
            for future in as_completed(futures):
                yield future.result()
    else:
        yield from _ray_map(fn, tasks, workers, address)


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a process gets when its parent dies (Linux)."""


def _worker_init(parent: int) -> None:
    """Set up a pool worker: one core, and it dies with the sweep (``parent``)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per worker, torch included
    die_with_parent(parent)


def die_with_parent(parent: int, poll_s: float = 0.5) -> None:
    """End this process when ``parent`` dies, even by ``kill -9`` (which lets it clean up
    nothing): on Linux the kernel sends SIGKILL (``prctl(PR_SET_PDEATHSIG)``); everywhere a
    daemon thread polls that the parent is still there (``os.getppid()``)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl: the thread below still ends the worker
    ppid = os.getppid()

    def gone() -> bool:
        if os.getppid() != ppid:  # reparented: the parent (or a forkserver) has died
            return True
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except OSError:
            pass
        return False

    def watch() -> None:
        while not gone():
            time.sleep(poll_s)
        os._exit(1)

    if gone():  # died before prctl took effect
        os._exit(1)
    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _ray_map(fn: Callable[..., Any], tasks: list[tuple], workers: int | None, address: str | None):
    try:
        import ray
    except ImportError:
        raise SystemExit("error: --executor ray needs Ray: pip install 'twocars[ray]'") from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"address": address or os.environ.get("RAY_ADDRESS")}
        if kwargs["address"] is None:
            kwargs["num_cpus"] = workers or os.cpu_count()
        root = str(Path(__file__).resolve().parent.parent)
        kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": root, "OMP_NUM_THREADS": "1"}}
        ray.init(**kwargs)
    remote = ray.remote(num_cpus=1)(fn)
    pending = [remote.remote(*task) for task in tasks]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield ray.get(ready[0])
