"""The benchmark: agents x scenarios x seeds, each trained (if it learns) and evaluated on the
scenario's fixed seeded starts, with a report over seeds.

    python -m benchmarks.run                       # the default suite
    python -m benchmarks.run --suite quick         # every agent and scenario, tiny budget
    python -m benchmarks.run --suite paper         # the reproduction of the paper
    python -m benchmarks.run --list                # the planned runs, then exit
    python -m benchmarks.run --agents facl,pn --scenarios paper_1v1 --seeds 0,1 --budget 300
    python -m benchmarks.run --resume              # skip the runs already finished in --out

One JSON record per run under ``<out>/runs`` (strict JSON, written atomically); a crashed run
is recorded as failed and the sweep goes on. ``--resume`` keeps the valid finished records of
the same runs (what they compute, wherever the folder is); the shared start sets under
``<out>/starts`` are checked before use. ``--suite paper`` honours ``--budget`` and one seed.
``--executor process`` (default) uses local processes (they end with the sweep, even when it
is killed), ``serial`` one process, ``ray`` Ray tasks (``pip install 'twocars[ray]'``;
``--address`` or ``RAY_ADDRESS`` reaches a cluster).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from itertools import product
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from agents.registry import agent_class, available
from benchmarks.records import RecordError, read_record, run_key
from benchmarks.report import write_report
from benchmarks.runner import EVAL_SEED, RunSpec, execute, start_set
from benchmarks.scenarios import SCENARIOS, get_scenario
from twocars.io import write_json_atomic

PURSUER_AGENTS = (
    "facl", "facl_improved", "facl_batched", "qlearning", "ppo", "pure_pursuit", "pn", "optimal",
)  # fmt: skip


@dataclass(frozen=True)
class Suite:
    agents: tuple[str, ...]
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: int
    n_eval: int
    curve_every: int
    curve_games: int


SUITES: dict[str, Suite | None] = {
    "quick": Suite(PURSUER_AGENTS, tuple(SCENARIOS), (0,), 40, 30, 20, 15),
    "default": Suite(PURSUER_AGENTS, tuple(SCENARIOS), (0, 1, 2), 1100, 200, 110, 50),
    "paper": None,  # benchmarks.paper: its own pipeline and report
}


def plan(suite: Suite, cache: str) -> tuple[list[RunSpec], list[str]]:
    """The runs of a suite, and the skipped combinations with the reason."""
    runs, skipped = [], []
    for scenario_name, agent, seed in product(suite.scenarios, suite.agents, suite.seeds):
        scenario = get_scenario(scenario_name)
        cls = agent_class(agent)
        reason = cls.unsupported(scenario.config(), scenario.role)
        co_cls = agent_class(scenario.co_learner) if scenario.co_learner else None
        own_loop = getattr(cls, "own_training", False)
        if not reason and co_cls is not None and own_loop != getattr(co_cls, "own_training", False):
            reason = "self-play pairs agents that train alike (online, or in their own loop)"
        if not reason and scenario.independent and not cls.learns:
            reason = "a fixed law: independent learners are the shared one"
        if not reason and scenario.independent and own_loop:
            reason = "trains in its own loop: independent learners learn side by side online"
        if not reason and scenario.co_learner and getattr(cls, "needs_scripted_opponent", False):
            reason = "plans against the scripted evader's known path"
        if reason:
            if seed == suite.seeds[0]:
                skipped.append(f"{agent} x {scenario_name}: {reason}")
            continue
        if not cls.learns and not scenario.co_learner and seed != suite.seeds[0]:
            continue  # a fixed law against a fixed law: every seed would give the same record
        runs.append(
            RunSpec(
                agent,
                scenario_name,
                seed,
                suite.budget,
                suite.n_eval,
                suite.curve_every,
                suite.curve_games,
                cache,
            )
        )
    return runs, skipped


MAX_SEED = 1_000_000
"""The largest run seed (the runs derive other seeds from it: 1000 + seed, 100 * seed + k)."""


def _names(
    parser: argparse.ArgumentParser,
    option: str,
    text: str | None,
    valid: Iterable[str],
    what: str,
    load: bool = False,
) -> tuple[str, ...] | None:
    """The comma-separated names of ``option`` (None: not given), each checked; a misuse is
    a one-line ``parser.error``. ``load``: agents, whose classes (``module:Class`` specs
    included) are imported here, so that a broken one is an error, not a traceback."""
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(","))
    if not any(names):
        parser.error(f"{option} is empty; give comma-separated {what}s, or leave it out")
    if "" in names:
        parser.error(f"{option} {text!r} has an empty {what} name")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        parser.error(f"{option} repeats {', '.join(repeated)}")
    valid = list(valid)
    for n in names:
        if n not in valid and not (load and ":" in n):
            parser.error(f"unknown {what} {n!r}; valid {what}s: {sorted(valid)}")
        if load:
            try:
                agent_class(n)
            except Exception as err:  # a plug-in's import can raise anything
                if not isinstance(err, ValueError):  # the registry's errors name the agent
                    err = ValueError(f"cannot load agent {n!r}: {type(err).__name__}: {err}")
                parser.error(str(err).replace("\n", " "))
    return names


def _seeds(parser: argparse.ArgumentParser, text: str | None) -> tuple[int, ...] | None:
    """The ``--seeds`` (None: not given): distinct integers in [0, MAX_SEED]."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    try:
        seeds = tuple(int(p) for p in parts)
    except ValueError:
        parser.error(f"--seeds must be comma-separated integers, got {text!r}")
    bad = [s for s in seeds if not 0 <= s <= MAX_SEED]
    if bad:
        parser.error(f"--seeds must be integers in [0, {MAX_SEED}], got {bad[0]}")
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        parser.error(f"--seeds repeats {', '.join(map(str, repeated))}")
    return seeds


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line, checked: every misuse is a one-line ``error:`` (exit code 2)."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.run",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--suite", default="default", help=f"one of {sorted(SUITES)} (default: default)"
    )
    parser.add_argument("--agents", help="comma-separated agent names or module:Class specs")
    parser.add_argument("--scenarios", help=f"comma-separated, of {sorted(SCENARIOS)}")
    parser.add_argument(
        "--seeds", help=f"comma-separated distinct integers in [0, {MAX_SEED}], e.g. 0,1,2"
    )
    parser.add_argument("--budget", type=int, help="training games per learning run")
    parser.add_argument("--out", help="results folder (default: results/<suite>)")
    parser.add_argument("--resume", action="store_true", help="skip runs already finished in --out")
    parser.add_argument(
        "--executor", choices=["serial", "process", "ray"], help="(default: process)"
    )
    parser.add_argument("--workers", type=int, help="parallel workers (default: all cores)")
    parser.add_argument(
        "--address", help="Ray cluster address (default: RAY_ADDRESS or a local Ray)"
    )
    parser.add_argument("--list", action="store_true", help="print the planned runs and exit")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.suite not in SUITES:
        parser.error(f"unknown suite {args.suite!r}; valid suites: {sorted(SUITES)}")
    if args.budget is not None and args.budget < 0:
        parser.error("--budget must be >= 0")
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    args.seed_list = _seeds(parser, args.seeds)
    if args.suite == "paper":
        _check_paper(parser, args)
    args.agent_names = _names(parser, "--agents", args.agents, available(), "agent", load=True)
    args.scenario_names = _names(parser, "--scenarios", args.scenarios, SCENARIOS, "scenario")
    args.executor = args.executor or "process"
    return args


def _check_paper(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--suite paper`` is one pipeline (benchmarks.paper): it honours ``--budget`` (its
    training games) and one ``--seeds`` value (agent seed s, training starts seed 1 + s);
    the options it cannot honour are errors, or noted when they change nothing."""
    for option, value in (("--agents", args.agents), ("--scenarios", args.scenarios)):
        if value is not None:
            parser.error(
                f"--suite paper trains and evaluates its own controllers in the paper's game; "
                f"{option} does not apply (use --suite default or quick)"
            )
    if args.seed_list is not None and len(args.seed_list) != 1:
        parser.error(
            "--suite paper takes one seed (--seeds s: agent seed s, training starts 1 + s)"
        )
    if args.budget is not None and args.budget < 1:
        parser.error("--suite paper needs --budget >= 1 (its training games)")
    ignored = [
        option
        for option, given in (
            ("--resume", args.resume),
            ("--executor", args.executor is not None),
            ("--workers", args.workers is not None),
            ("--address", args.address is not None),
        )
        if given
    ]
    if ignored:
        print(
            f"note: --suite paper runs in this process from scratch; it ignores {', '.join(ignored)}",
            file=sys.stderr,
        )


def main(argv: list[str] | None = None) -> list[dict[str, Any]] | dict[str, Any]:
    args = parse(argv)
    out = Path(args.out or f"results/{args.suite}")
    suite = SUITES[args.suite]
    if suite is None:
        from benchmarks import paper

        seed = args.seed_list[0] if args.seed_list else 0
        games = "1100 games" if args.budget is None else f"{args.budget} games"
        if args.list:
            print(
                f"paper: train facl and facl_improved ({games} each, seed {seed}), "
                "evaluate 7 controllers on 500 capturable starts"
            )
            return []
        results = paper.run(
            out,
            train_seed=1 + seed,
            agent_seed=seed,
            games=args.budget,
            progress=not args.no_progress,
        )
        print((out / "report.md").read_text())
        return results
    suite = replace(
        suite,
        agents=args.agent_names or suite.agents,
        scenarios=args.scenario_names or suite.scenarios,
        seeds=args.seed_list or suite.seeds,
        budget=suite.budget if args.budget is None else args.budget,
    )
    runs, skipped = plan(suite, str(out / "starts"))
    if args.list:
        for spec in runs:
            print(f"{spec.run_id}  budget={spec.budget} eval={spec.n_eval}")
        for s in skipped:
            print(f"skipped: {s}")
        print(f"{len(runs)} runs")
        return []
    records = sweep(
        runs, out, args.resume, args.executor, args.workers, args.address, not args.no_progress
    )
    table = write_report(out, records, f"twocars benchmark: suite {args.suite}")
    print(table)
    print(f"report: {out / 'report.md'}")
    return records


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
) -> list[dict[str, Any]]:
    """Execute the runs not yet finished, writing each record as it completes."""
    folder = out / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    done: dict[str, dict[str, Any]] = {}
    if resume:
        for spec in runs:
            record = finished(spec, folder / f"{spec.run_id}.json")
            if record is not None:
                done[spec.run_id] = record
    todo = [s for s in runs if s.run_id not in done]
    starts = sorted(
        {(s.scenario, "eval", EVAL_SEED, s.n_eval, s.cache) for s in todo}
        | {
            (s.scenario, "train", 1000 + s.seed, s.budget, s.cache)
            for s in todo
            if (agent_class(s.agent).learns or get_scenario(s.scenario).co_learner) and s.budget
        }
    )
    bar = tqdm(total=len(starts) + len(todo), desc="benchmark", disable=not progress, initial=0)
    if done:
        bar.write(f"resuming: {len(done)} runs already finished")
    records = dict(done)
    t0 = time.perf_counter()
    try:
        for _ in _map(start_set, starts, executor, workers, address):  # shared start sets first
            bar.update()
        for record in _map(execute, [(s,) for s in todo], executor, workers, address):
            _write_record(folder / f"{record['run_id']}.json", record)
            records[record["run_id"]] = record
            bar.set_postfix_str(f"{record['run_id']}: {record['status']}")
            if record["status"] != "ok":
                bar.write(f"run {record['run_id']} failed: {record.get('error')}")
            bar.update()
    except KeyboardInterrupt:
        bar.close()
        print(
            f"\ninterrupted: {len(records)} finished runs are kept in {folder}; rerun with --resume",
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


if __name__ == "__main__":
    main()
