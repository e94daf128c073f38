"""The benchmark: agents x scenarios x seeds, each trained (if it learns) and evaluated on the
scenario's fixed seeded starts, with a report over seeds.

    python -m benchmarks.run                       # the default suite
    python -m benchmarks.run --suite quick         # every agent and scenario, tiny budget
    python -m benchmarks.run --suite paper         # the reproduction of the paper
    python -m benchmarks.run --list                # the planned runs, then exit
    python -m benchmarks.run --agents facl,pn --scenarios paper_1v1 --seeds 0,1 --budget 300
    python -m benchmarks.run --resume              # skip the runs already finished in --out
    python -m benchmarks.run --scenarios mymodule:my_scenario --agents pn,facl   # a plug-in

The suites run every registered scenario (``benchmarks.scenarios``: the built-in ones, those
registered and the ``twocars.scenarios`` entry points) with every registered agent that
declares the scenario's side in its ``benchmark_roles`` (``agents.base.Agent``).

One JSON record per run under ``<out>/runs`` (strict JSON, written atomically); a crashed run
is recorded as failed and the sweep goes on. ``--resume`` keeps the valid finished records of
the same runs (what they compute, wherever the folder is); the shared start sets under
``<out>/starts`` are checked before use. ``--suite paper`` honours ``--budget`` and ``--seeds``.
``--executor process`` (default) uses local processes (they end with the sweep, even when it
is killed), ``serial`` one process, ``ray`` Ray tasks (``pip install 'twocars[ray]'``;
``--address`` or ``RAY_ADDRESS`` reaches a cluster).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from benchmarks.cli import MAX_SEED, parse
from benchmarks.report import write_report
from benchmarks.suites import SUITES, Suite, plan
from benchmarks.sweep import die_with_parent, finished, sweep
from twocars.malloc import keep_freed_memory

__all__ = ["MAX_SEED", "SUITES", "Suite", "die_with_parent", "finished", "main", "plan", "sweep"]


def main(argv: list[str] | None = None) -> list[dict[str, Any]] | dict[str, Any]:
    args = parse(argv, __doc__)
    keep_freed_memory()  # batched arenas' temporaries reuse memory (process-wide: opt-in)
    out = Path(args.out or f"results/{args.suite}")
    suite = SUITES[args.suite]
    if suite is None:
        from benchmarks import paper

        seeds = args.seed_list or paper.DEFAULT_SEEDS
        games = "1100 games" if args.budget is None else f"{args.budget} games"
        if args.list:
            print(
                f"paper: train facl and facl_improved ({games} each, seeds "
                f"{','.join(map(str, seeds))}), "
                "evaluate them and 6 other controllers on 500 capturable starts"
            )
            return []
        results = paper.run(
            out,
            seeds=seeds,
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


if __name__ == "__main__":
    main()
