"""The benchmark: agents x scenarios x seeds, each trained (if it learns) and evaluated on the
scenario's fixed seeded starts, with a report over seeds.

    python -m benchmarks.run                       # the default suite
    python -m benchmarks.run --suite quick         # every agent and scenario, tiny budget
    python -m benchmarks.run --suite paper         # the reproduction of the paper
    python -m benchmarks.run --list                # the planned runs, then exit
    python -m benchmarks.run --agents facl,pn --scenarios paper_1v1 --seeds 0,1 --budget 300
    python -m benchmarks.run --resume              # skip the runs already finished in --out

One JSON record per run under ``<out>/runs`` (written atomically); a crashed run is recorded
as failed and the sweep goes on. ``--executor process`` (default) uses local processes,
``serial`` one process, ``ray`` Ray tasks (``pip install 'twocars[ray]'``; ``--address`` or
``RAY_ADDRESS`` reaches a cluster).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from itertools import product
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from agents.registry import agent_class, available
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


def _names(
    text: str | None, valid: Iterable[str], what: str, allow_specs: bool = False
) -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    valid = list(valid)
    for n in names:
        if n not in valid and not (allow_specs and ":" in n):
            raise SystemExit(f"error: unknown {what} {n!r}; valid {what}s: {sorted(valid)}")
    return names


def parse(argv: list[str] | None) -> argparse.Namespace:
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
    parser.add_argument("--seeds", help="comma-separated integers, e.g. 0,1,2")
    parser.add_argument("--budget", type=int, help="training games per learning run")
    parser.add_argument("--out", help="results folder (default: results/<suite>)")
    parser.add_argument("--resume", action="store_true", help="skip runs already finished in --out")
    parser.add_argument("--executor", default="process", choices=["serial", "process", "ray"])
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
    return args


def main(argv: list[str] | None = None) -> list[dict[str, Any]] | dict[str, Any]:
    args = parse(argv)
    out = Path(args.out or f"results/{args.suite}")
    suite = SUITES[args.suite]
    if suite is None:
        from benchmarks import paper

        if args.list:
            print(
                "paper: train facl and facl_improved (1100 games each), evaluate 7 controllers on 500 capturable starts"
            )
            return []
        results = paper.run(out, progress=not args.no_progress)
        print((out / "report.md").read_text())
        return results
    agents = _names(args.agents, available(), "agent", allow_specs=True)
    scenarios = _names(args.scenarios, SCENARIOS, "scenario")
    try:
        seeds = tuple(int(s) for s in args.seeds.split(",")) if args.seeds else None
    except ValueError:
        raise SystemExit(
            f"error: --seeds must be comma-separated integers, got {args.seeds!r}"
        ) from None
    suite = replace(
        suite,
        agents=agents or suite.agents,
        scenarios=scenarios or suite.scenarios,
        seeds=seeds or suite.seeds,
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
            path = folder / f"{spec.run_id}.json"
            if path.exists():
                try:
                    record = json.loads(path.read_text())
                except json.JSONDecodeError:
                    continue  # unreadable: run again
                if record.get("status") == "ok" and record.get("spec") == asdict(spec):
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
            write_json_atomic(folder / f"{record['run_id']}.json", record)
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
            max_workers=workers or os.cpu_count(), initializer=_worker_init
        ) as pool:
            futures = [pool.submit(fn, *task) for task in tasks]
            for future in as_completed(futures):
                yield future.result()
    else:
        yield from _ray_map(fn, tasks, workers, address)


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per worker, torch included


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
