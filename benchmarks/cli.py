"""The command line of ``python -m benchmarks.run``: parsed and checked, every misuse a
one-line ``error:`` at parse time."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable
from typing import Any

from agents.registry import agent_class, available
from agents.tracks import TRACKS
from benchmarks.scenarios import available_scenarios, get_scenario
from benchmarks.suites import SUITES

MAX_SEED = 1_000_000
"""The largest run seed (the runs derive other seeds from it: 1000 + seed, 100 * seed + k)."""


def _names(
    parser: argparse.ArgumentParser,
    option: str,
    text: str | None,
    valid: Iterable[str],
    what: str,
    load: Callable[[str], Any],
) -> tuple[str, ...] | None:
    """The comma-separated names of ``option`` (None: not given), each checked; a misuse is
    a one-line ``parser.error``. Each is loaded (``load``: agents' classes, scenarios, their
    ``module:name`` specs included) here, so that a broken plug-in is an error, not a
    traceback."""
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
        if n not in valid and ":" not in n:
            parser.error(f"unknown {what} {n!r}; valid {what}s: {sorted(valid)}")
        try:
            load(n)
        except Exception as err:  # a plug-in's import can raise anything
            if not isinstance(err, ValueError):  # the registries' errors name the plug-in
                err = ValueError(f"cannot load {what} {n!r}: {type(err).__name__}: {err}")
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


def parse(argv: list[str] | None, description: str | None = None) -> argparse.Namespace:
    """The command line of ``benchmarks.run`` (``description``: its help text), checked:
    every misuse is a one-line ``error:`` (exit code 2)."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.run",
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--suite", default="default", help=f"one of {sorted(SUITES)} (default: default)"
    )
    parser.add_argument("--agents", help="comma-separated agent names or module:Class specs")
    parser.add_argument(
        "--scenarios",
        help=f"comma-separated, of {available_scenarios()} or module:name specs",
    )
    parser.add_argument(
        "--seeds", help=f"comma-separated distinct integers in [0, {MAX_SEED}], e.g. 0,1,2"
    )
    parser.add_argument(
        "--track",
        choices=TRACKS,
        help="run this track only (default: the suite's; paper: the paper's budget in games, "
        "converged: each learner's declared env-steps and settings, agents.tracks)",
    )
    parser.add_argument("--budget", type=int, help="paper track: training games per learning run")
    parser.add_argument(
        "--steps",
        type=int,
        help="converged track: env-steps per learning run (default: each agent's declared)",
    )
    parser.add_argument(
        "--save-agents",
        action="store_true",
        help="save every trained agent to <out>/agents/<run_id>.npz (Agent.load reads it)",
    )
    parser.add_argument(
        "--out",
        help="results folder (default: results/<suite>; an ad-hoc run: a dated folder)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="resume the suite that wrote --out (its plan.json), keeping its finished runs",
    )
    parser.add_argument(
        "--replan",
        action="store_true",
        help="let this command replace the plan of --out by its own (refused otherwise; with "
        "--resume its finished runs that are in the new plan are kept)",
    )
    parser.add_argument(
        "--executor", choices=["serial", "process", "ray"], help="(default: process)"
    )
    parser.add_argument("--workers", type=int, help="parallel workers (default: all cores)")
    parser.add_argument(
        "--address", help="Ray cluster address (default: RAY_ADDRESS or a local Ray)"
    )
    parser.add_argument("--list", action="store_true", help="print the planned runs and exit")
    parser.add_argument(
        "--report",
        action="store_true",
        help="write --out's report from its finished runs, running none (a suite part run: "
        "the report says how many of its plan's runs it holds)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.suite not in SUITES:
        parser.error(f"unknown suite {args.suite!r}; valid suites: {sorted(SUITES)}")
    if args.budget is not None and args.budget < 0:
        parser.error("--budget must be >= 0")
    if args.steps is not None and args.steps < 1:
        parser.error("--steps must be >= 1")
    if args.steps is not None and args.track == "paper":
        parser.error("--steps sets the converged track's budget; the paper track's is --budget")
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    args.seed_list = _seeds(parser, args.seeds)
    if args.suite == "paper":
        _check_paper(parser, args)
    args.agent_names = _names(parser, "--agents", args.agents, available(), "agent", agent_class)
    args.scenario_names = _names(
        parser, "--scenarios", args.scenarios, available_scenarios(), "scenario", get_scenario
    )
    adhoc = is_adhoc(args)
    if args.report and (not args.out or args.suite == "paper" or adhoc or args.resume):
        parser.error(
            "--report writes the report of the suite that wrote a folder: --out FOLDER "
            "--report alone (the folder's plan gives the rest)"
        )
    if args.suite != "paper" and args.resume and adhoc and not args.out:
        parser.error(
            "--resume of an ad-hoc run needs the folder it wrote: --out FOLDER --resume "
            "(the folder's plan gives the rest)"
        )
    args.executor = args.executor or "process"
    return args


def is_adhoc(args: argparse.Namespace) -> bool:
    """Whether the options change the suite (an ad-hoc run, written to a folder of its own)."""
    changes = (args.agent_names, args.scenario_names, args.seed_list, args.budget, args.steps)
    return any(x is not None for x in changes) or args.track is not None


def _check_paper(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--suite paper`` is one pipeline (benchmarks.paper): it honours ``--budget`` (its
    training games) and ``--seeds`` (each seed s: agent seed s, training starts seed 1 + s);
    the options it cannot honour are errors, or noted when they change nothing."""
    for option, value in (
        ("--agents", args.agents),
        ("--scenarios", args.scenarios),
        ("--track", args.track),
        ("--steps", args.steps),
    ):
        if value is not None:
            parser.error(
                f"--suite paper trains and evaluates its own controllers in the paper's game; "
                f"{option} does not apply (use --suite default or quick)"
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
            ("--save-agents", args.save_agents),
        )
        if given
    ]
    if ignored:
        print(
            f"note: --suite paper runs in this process from scratch; it ignores {', '.join(ignored)}",
            file=sys.stderr,
        )
