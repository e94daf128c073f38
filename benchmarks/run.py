"""The benchmark: agents x scenarios x seeds, each trained (if it learns) and evaluated on the
scenario's fixed seeded starts, with a report over seeds.

    python -m benchmarks.run                       # the default suite
    python -m benchmarks.run --suite quick         # the paper track's agents, tiny budget
    python -m benchmarks.run --suite paper         # the reproduction of the paper
    python -m benchmarks.run --list                # the planned runs, then exit
    python -m benchmarks.run --agents facl,pn --scenarios paper_1v1 --seeds 0,1 --budget 300
    python -m benchmarks.run --suite full          # both tracks, 10 seeds: the headline figures
    python -m benchmarks.run --track converged --scenarios paper_1v1   # the converged track
    python -m benchmarks.run --save-agents         # every trained agent to <out>/agents/
    python -m benchmarks.run --out results/quick --resume   # resume the suite that wrote it
    python -m benchmarks.run --out results/full --report    # the report of its finished runs so far
    python -m benchmarks.run --scenarios mymodule:my_scenario --agents pn,facl   # a plug-in

Two tracks (``agents.tracks``): ``paper``, the paper's budget (100 critic-only + 1000 games)
for every learner, and ``converged``, each learner's declared budget in env-steps with its
tuned settings, its learning curve against env-steps and wall-clock. The default suite runs
both on the paper's game (the paper track on every scenario), ``full`` both everywhere;
``--track`` picks one, ``--steps`` changes the converged budget. ``--save-agents`` writes
every trained agent to ``<out>/agents/<run_id>.npz`` (``Agent.load`` reads it back).

The suites run every registered scenario (``benchmarks.scenarios``: the built-in ones, those
registered and the ``twocars.scenarios`` entry points) with every registered agent that
declares the scenario's side in its ``benchmark_roles`` (``agents.base.Agent``).

A suite writes to ``results/<suite>``; an ad-hoc run (``--agents``, ``--scenarios``,
``--seeds`` or ``--budget`` given) to a dated folder of its own (or ``--out``), so it never
replaces a suite's results. Each folder keeps its plan (``plan.json``): ``--resume`` resumes
the suite that wrote it; a command that would replace it by another plan (another suite, or
the same one with other agents, scenarios, seeds, tracks or budgets) is refused unless it
says ``--replan``, and a plan that cannot be read is an error (never replaced). One JSON
record per run under ``<out>/runs`` (strict JSON, written atomically); a crashed run is
recorded as failed and the sweep goes on. ``--resume`` keeps the valid finished records of
the same runs (what they compute, wherever the folder is); the shared start sets under
``<out>/starts`` are checked before use. ``--suite paper`` honours ``--budget`` and ``--seeds``.
``--executor process`` (default) uses local processes (they end with the sweep, even when it
is killed), ``serial`` one process, ``ray`` Ray tasks (``pip install 'twocars[ray]'``;
``--address`` or ``RAY_ADDRESS`` reaches a cluster).
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from benchmarks.cli import MAX_SEED, is_adhoc, parse
from benchmarks.provenance import complete_scenarios, metadata
from benchmarks.report import write_report
from benchmarks.suites import SUITES, Suite, plan
from benchmarks.sweep import die_with_parent, finished, sweep
from twocars.io import write_json_atomic
from twocars.malloc import keep_freed_memory

__all__ = ["MAX_SEED", "SUITES", "Suite", "die_with_parent", "finished", "main", "plan", "sweep"]


PLAN = "plan.json"
"""The file of a results folder naming the suite that wrote it and its plan (what
``--resume`` resumes)."""


def _out_folder(args: Any) -> Path:
    """Where the run writes: ``--out``; else ``results/<suite>`` for a suite as defined, and
    a dated folder of its own for an ad-hoc run (a suite changed by ``--agents``,
    ``--scenarios``, ``--seeds`` or ``--budget``), which so never replaces a suite's results."""
    if args.out:
        return Path(args.out)
    if not args.adhoc:
        return Path(f"results/{args.suite}")
    return Path(f"results/{args.suite}-adhoc-{time.strftime('%Y%m%d-%H%M%S')}")


def read_plan(out: Path) -> dict[str, Any] | None:
    """The plan a sweep wrote in ``out`` (None: none there). A plan there that cannot be
    read is an error, not a fresh start: running over it would replace it."""
    path = out / PLAN
    if not path.exists():
        return None
    try:
        plan_data = json.loads(path.read_text())
        Suite.from_dict(plan_data["suite_plan"])
        if isinstance(plan_data.get("suite"), str):
            return plan_data
        problem = "it names no suite"
    except (OSError, ValueError, KeyError, TypeError) as error:
        problem = f"{type(error).__name__}: {error}"
    raise SystemExit(f"{path} cannot be read ({problem}); mend or delete it, or give another --out")


def _check_folder(out: Path, name: str, previous: dict[str, Any] | None, resume: bool) -> None:
    """Say when ``--resume`` finds nothing to resume (another plan there: ``_check_replaced``)."""
    if previous is None and resume:
        print(f"--resume: no {PLAN} in {out}: running suite {name} there from the start")


def _check_replaced(
    out: Path, existing: dict[str, Any], name: str, suite: Suite, runs: list[Any], warn_only: bool
) -> None:
    """Refuse a command whose plan would replace the different plan ``out`` holds (another
    suite's, or its own changed: its finished runs would be left out of the folder's report
    and of ``--resume``); with ``warn_only`` (``--list``), say so instead."""
    if existing["suite"] == name and Suite.from_dict(existing["suite_plan"]) == suite:
        return  # the same suite (its runs follow the registered agents and scenarios)
    finished = len(list((out / "runs").glob("*.json")))
    message = (
        f"{out} holds suite {existing['suite']!r}'s plan ({finished} of its "
        f"{len(existing.get('runs', []))} runs finished), and this command plans other runs "
        f"({len(runs)}): running it would replace that plan. Carry the plan on with --out "
        f"{out} --resume and no --agents, --scenarios, --seeds, --track, --budget or --steps; "
        "give these runs another --out; or pass --replan to replace the plan (with --resume, "
        "its finished runs that are in the new plan are kept)"
    )
    if warn_only:
        print(f"note: {message}")
        return
    raise SystemExit(message)


def main(argv: list[str] | None = None) -> list[dict[str, Any]] | dict[str, Any]:
    command = "python -m benchmarks.run " + shlex.join(sys.argv[1:] if argv is None else argv)
    args = parse(argv, __doc__)
    keep_freed_memory()  # batched arenas' temporaries reuse memory (process-wide: opt-in)
    args.adhoc = changed = is_adhoc(args)  # (a resumed ad-hoc plan stays ad hoc, below)
    out = _out_folder(args)
    suite = SUITES[args.suite]
    if suite is None:
        return _paper(args, out)
    name = args.suite
    previous = existing = read_plan(out)
    if args.report and previous is None:
        raise SystemExit(f"--report: {out / PLAN} not found: no suite wrote {out}")
    if not args.list:
        _check_folder(out, name, previous, args.resume or args.report)
    if not (args.resume or args.report):
        previous = None  # a suite run afresh (its own folder, or the same suite's again)
    if previous is not None:  # resume the suite that wrote the folder
        name, suite = previous["suite"], Suite.from_dict(previous["suite_plan"])
        args.adhoc = args.adhoc or previous.get("adhoc", False)
    suite = replace(
        suite,
        agents=args.agent_names or suite.agents,
        scenarios=args.scenario_names or suite.scenarios,
        seeds=args.seed_list or suite.seeds,
        budget=suite.budget if args.budget is None else args.budget,
        tracks=suite.tracks if args.track is None else (args.track,),
        # scenarios named with --track converged: the converged track runs on them all
        converged_everywhere=suite.converged_everywhere
        or (args.track == "converged" and args.scenario_names is not None),
        steps=suite.steps if args.steps is None else args.steps,
    )
    runs, skipped = plan(suite, str(out / "starts"))
    carry_on = (args.resume or args.report) and not changed  # the folder's plan as it is
    if existing is not None and not (carry_on or args.replan):
        _check_replaced(out, existing, name, suite, runs, warn_only=args.list)
    if args.list:
        for spec in runs:
            unit = "env-steps" if spec.track == "converged" else "games"
            print(
                f"{spec.run_id}  track={spec.track} budget={spec.budget} {unit} eval={spec.n_eval}"
            )
        for s in skipped:
            print(f"skipped: {s}")
        print(f"{len(runs)} runs, {len(skipped)} combinations skipped (suite {name}, {out})")
        return []
    if args.report and previous is not None:  # (no plan: refused above)
        return _report(out, name, suite, runs, skipped, previous["command"], args.adhoc)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SystemExit(f"cannot write the results to {out}: {error}") from None
    plan_data = {
        "suite": name,
        "adhoc": args.adhoc,
        "suite_plan": suite.to_dict(),
        "command": command,
        "runs": [spec.run_id for spec in runs],
        "skipped": skipped,
    }
    write_json_atomic(out / PLAN, plan_data)
    t0 = time.perf_counter()
    records = sweep(
        runs,
        out,
        args.resume,
        args.executor,
        args.workers,
        args.address,
        not args.no_progress,
        _resume_command(out),
        str(out / "agents") if args.save_agents else "",
    )
    meta = metadata(
        _label(name, args.adhoc),
        suite,
        runs,
        skipped,
        command,
        args.executor,
        time.perf_counter() - t0,
    )
    table = write_report(out, records, f"twocars benchmark: suite {meta['suite']}", meta)
    print(table)
    print(f"report: {out / 'report.md'}")
    return records


def _resume_command(out: Path) -> str:
    """The command that carries on the suite in ``out``."""
    return f"python -m benchmarks.run --out {shlex.quote(str(out))} --resume"


def _label(name: str, adhoc: bool) -> str:
    """The suite's name as its report gives it."""
    return f"{name} (ad hoc)" if adhoc else name


def _report(
    out: Path,
    name: str,
    suite: Suite,
    runs: list[Any],
    skipped: list[str],
    command: str,
    adhoc: bool,
) -> list[dict[str, Any]]:
    """The report of the folder's finished runs (``--report``), none run: those of the
    scenarios whose runs have all finished, with the suite's metadata and how many of its
    plan's runs finished (``finished``, per scenario ``finished_by_scenario``)."""
    records = [r for spec in runs if (r := finished(spec, out / "runs" / f"{spec.run_id}.json"))]
    if not records:
        raise SystemExit(f"--report: {out} holds no finished run of its plan")
    meta = metadata(_label(name, adhoc), suite, runs, skipped, command)
    meta["finished"] = len(records)
    meta["finished_by_scenario"] = {
        scenario: [sum(r["spec"]["scenario"] == scenario for r in records),
                   sum(spec.scenario == scenario for spec in runs)]
        for scenario in meta["scenarios"]
    }  # fmt: skip
    done = {r["run_id"] for r in records}
    groups: dict[tuple[str, str, str], bool] = {}
    for spec in runs:  # (scenario, agent, track): whether all its seeds' runs have finished
        key = (spec.scenario, spec.agent, spec.track)
        groups[key] = groups.get(key, True) and spec.run_id in done
    meta["complete_groups"] = [list(k) for k, whole in groups.items() if whole]
    meta["resume_command"] = _resume_command(out)
    complete = complete_scenarios(meta)
    if not complete:
        raise SystemExit(f"--report: no scenario of {out} has finished all its runs yet")
    shown = [r for r in records if r["spec"]["scenario"] in complete]  # no means of some seeds
    write_report(out, shown, f"twocars benchmark: suite {meta['suite']}", meta)
    print(f"report: {out / 'report.md'} ({len(records)} of {len(runs)} runs finished)")
    return records


def _paper(args: Any, out: Path) -> list[dict[str, Any]] | dict[str, Any]:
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
    results = paper.run(out, seeds=seeds, games=args.budget, progress=not args.no_progress)
    print((out / "report.md").read_text())
    return results


if __name__ == "__main__":
    main()
