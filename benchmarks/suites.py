"""The benchmark's suites and their plans: which agents run in which scenarios, with which
seeds and budgets. The lists come from declarations, not names: a suite runs every
registered scenario, each with every registered agent that declares the scenario's side in
its ``benchmark_roles``; a combination the agent, the scenario or its opponent rules out is
skipped, with the reason (``benchmarks.runner.compatible``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from itertools import product
from typing import Any

from agents.registry import agent_class, benchmarked
from benchmarks.runner import RunSpec, compatible
from benchmarks.scenarios import available_scenarios, get_scenario


@dataclass(frozen=True)
class Suite:
    agents: tuple[str, ...] | None
    """The agents (None: every registered one benchmarked on each scenario's side)."""
    scenarios: tuple[str, ...] | None
    """The scenarios (None: every registered one)."""
    seeds: tuple[int, ...]
    budget: int
    n_eval: int
    curve_every: int
    curve_games: int

    def to_dict(self) -> dict[str, Any]:
        """The suite as JSON (a folder's ``plan.json``)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Suite:
        """The suite of ``to_dict``; ``ValueError`` if ``data`` is not one."""
        try:
            return cls(
                agents=None if data["agents"] is None else tuple(map(str, data["agents"])),
                scenarios=None if data["scenarios"] is None else tuple(map(str, data["scenarios"])),
                seeds=tuple(int(s) for s in data["seeds"]),
                **{k: int(data[k]) for k in ("budget", "n_eval", "curve_every", "curve_games")},
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"not a suite: {err!r}") from None


SUITES: dict[str, Suite | None] = {
    "quick": Suite(None, None, (0,), 40, 30, 20, 15),
    "default": Suite(None, None, (0, 1, 2), 1100, 200, 110, 50),
    "full": Suite(None, None, tuple(range(10)), 1100, 200, 110, 50),  # the headline figures
    "paper": None,  # benchmarks.paper: its own pipeline and report
}


def plan(suite: Suite, cache: str) -> tuple[list[RunSpec], list[str]]:
    """The runs of a suite, and the skipped combinations with the reason."""
    runs, skipped = [], []
    for scenario_name in suite.scenarios or available_scenarios():
        scenario = get_scenario(scenario_name)
        agents = suite.agents or benchmarked(scenario.role)
        for agent, seed in product(agents, suite.seeds):
            reason = compatible(agent, scenario)
            if reason:
                if seed == suite.seeds[0]:
                    skipped.append(f"{agent} x {scenario_name}: {reason}")
                continue
            fixed = agent_class(agent).training == "none" and not scenario.opponent_learns()
            if fixed and seed != suite.seeds[0]:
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
