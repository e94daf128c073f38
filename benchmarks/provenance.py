"""What produced a report: the suite and its plan, the installed versions, the machine, the
date and the command line (``metadata``, written as ``metadata.json``), and for a suite run
only in part, what it holds so far (``partial_lines``)."""

from __future__ import annotations

from typing import Any

VERSIONED = ("twocars", "numpy", "pymunk", "torch", "stable-baselines3", "scipy", "matplotlib")
"""The packages whose versions a report records."""


def versions() -> dict[str, str]:
    """The installed versions of ``VERSIONED`` ("not installed" for one missing)."""
    from importlib.metadata import PackageNotFoundError, version

    found = {}
    for name in VERSIONED:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "not installed"
    return found


def metadata(
    suite_name: str,
    suite: Any,
    runs: list[Any],
    skipped: list[str],
    command: str,
    executor: str = "",
    wall_time_s: float = float("nan"),
) -> dict[str, Any]:
    """What produced a report: the suite and its plan, the versions, the machine, the date
    and the command line."""
    import datetime
    import os
    import platform

    agents = sorted({s.agent for s in runs})
    scenarios = sorted({s.scenario for s in runs}, key=[s.scenario for s in runs].index)
    return {
        "suite": suite_name,
        "agents": agents,
        "scenarios": scenarios,
        "seeds": list(suite.seeds),
        "budget": suite.budget,
        "tracks": list(suite.tracks),
        "converged_budgets": {s.run_id: s.budget for s in runs if s.track == "converged"},
        "n_eval": suite.n_eval,
        "curve_every": suite.curve_every,
        "curve_games": suite.curve_games,
        "runs": len(runs),
        "skipped": list(skipped),
        "versions": versions(),
        "machine": f"{os.cpu_count()} cores, {platform.machine()}, {platform.system()} "
        f"{platform.release()}, Python {platform.python_version()}",
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "executor": executor,
        "wall_time_s": wall_time_s,
    }


def is_partial(meta: dict[str, Any]) -> bool:
    """Whether ``meta`` is a report's of a suite only part run (``--report``)."""
    return meta.get("finished", meta["runs"]) < meta["runs"]


def complete_scenarios(meta: dict[str, Any]) -> list[str]:
    """The scenarios whose runs have all finished (of a part-run suite's ``meta``: those its
    report shows)."""
    return [s for s, (k, n) in meta.get("finished_by_scenario", {}).items() if k == n]


def complete_groups(meta: dict[str, Any]) -> set[tuple[str, str, str]]:
    """The (scenario, agent, track) whose runs, every seed's, have all finished (of a
    part-run suite's ``meta``): a partly run scenario's figures that are whole."""
    return {(s, a, t) for s, a, t in meta.get("complete_groups", [])}


def partial_lines(meta: dict[str, Any]) -> list[str]:
    """The lines saying a report holds only part of its suite (``--report`` on a folder
    whose suite is still to be resumed): how many runs, per scenario, and how to go on."""
    if not is_partial(meta):
        return []
    done, by, complete = meta["finished"], meta["finished_by_scenario"], complete_scenarios(meta)
    begun = [f"{s} ({k} of {n})" for s, (k, n) in by.items() if 0 < k < n]
    return [
        f"- **partial: {done} of the suite's {meta['runs']} runs have finished**; complete: "
        f"{', '.join(complete) or 'no scenario'}; begun: {', '.join(begun) or 'none'}; the "
        f"rest not yet run; this report shows the complete scenarios only. Going on: "
        f"`{meta.get('resume_command', '--resume')}`"
    ]
