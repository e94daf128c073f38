"""The benchmark's suites and their plans: which agents run in which scenarios, on which
tracks (``agents.tracks``), with which seeds and budgets. The lists come from declarations, not names: a suite runs every
registered scenario, each with every registered agent that declares the scenario's side in
its ``benchmark_roles`` (and the track in its ``benchmark_tracks``); a combination the agent, the scenario or its opponent rules out is
skipped, with the reason (``benchmarks.runner.compatible``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from itertools import product
from typing import Any

from agents.registry import agent_class, benchmarked
from agents.tracks import TRACKS
from benchmarks.runner import RunSpec, compatible, on_track
from benchmarks.scenarios import available_scenarios, get_scenario


@dataclass(frozen=True)
class Suite:
    agents: tuple[str, ...] | None
    """The agents (None: every registered one benchmarked on each scenario's side)."""
    scenarios: tuple[str, ...] | None
    """The scenarios (None: every registered one)."""
    seeds: tuple[int, ...]
    budget: int
    """Paper-track training games per learning run."""
    n_eval: int
    curve_every: int
    """Paper track: games between learning-curve points."""
    curve_games: int
    tracks: tuple[str, ...] = ("paper",)
    """The tracks run (``agents.tracks.TRACKS``)."""
    converged_everywhere: bool = True
    """Whether the converged track runs on all the suite's scenarios, or only on those
    declaring ``Scenario.headline`` (the paper's game)."""
    steps: int = 0
    """Converged-track env-steps per learning run (0: each agent's declared budget)."""
    best_response_learners: bool = False
    """Whether an ``exploited`` scenario (the pursuer against best responses) runs the
    learners too (else the fixed laws only)."""
    best_response_unbatched: bool = True
    """Whether an ``exploited`` scenario runs the pursuers without an array version too
    (their best responses play them game by game: ``SLOW_BEST_RESPONSE``)."""

    def __post_init__(self) -> None:
        bad = [t for t in self.tracks if t not in TRACKS]
        if bad or not self.tracks:
            raise ValueError(f"tracks must be some of {TRACKS}, got {self.tracks!r}")

    def to_dict(self) -> dict[str, Any]:
        """The suite as JSON (a folder's ``plan.json``)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Suite:
        """The suite of ``to_dict``; ``ValueError`` if ``data`` is not one (a plan written
        before there were tracks is a paper-track suite)."""

        def names(value: Any) -> tuple[str, ...] | None:
            return None if value is None else tuple(map(str, value))

        try:
            return cls(
                agents=names(data["agents"]),
                scenarios=names(data["scenarios"]),
                seeds=tuple(int(s) for s in data["seeds"]),
                **{k: int(data[k]) for k in ("budget", "n_eval", "curve_every", "curve_games")},
                tracks=tuple(map(str, data.get("tracks", ("paper",)))),
                converged_everywhere=bool(data.get("converged_everywhere", True)),
                steps=int(data.get("steps", 0)),
                best_response_learners=bool(data.get("best_response_learners", False)),
                best_response_unbatched=bool(data.get("best_response_unbatched", True)),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"not a suite: {err!r}") from None


SLOW_BEST_RESPONSE = (
    "no array version: its best responses play it game by game (13-23 minutes a seed on "
    "one core, measured), beyond this suite's budget; `full` runs them"
)
"""Why a suite without ``best_response_unbatched`` skips a pursuer's best responses."""

SUITES: dict[str, Suite | None] = {
    "quick": Suite(None, None, (0,), 40, 30, 20, 15),
    # both tracks, the converged one on the headline game only
    "default": Suite(
        None,
        None,
        (0, 1, 2),
        1100,
        200,
        110,
        50,
        TRACKS,
        converged_everywhere=False,
        best_response_unbatched=False,
    ),
    # the headline figures: both tracks, every scenario, 10 seeds
    "full": Suite(
        None, None, tuple(range(10)), 1100, 200, 110, 50, TRACKS, best_response_learners=True
    ),
    "paper": None,  # benchmarks.paper: its own pipeline and report
}


def plan(suite: Suite, cache: str) -> tuple[list[RunSpec], list[str]]:
    """The runs of a suite, and the skipped combinations with the reason. The runs go
    scenario by scenario -- the headline game first, the exploited one (the longest runs)
    last -- so a suite run across sessions (``--resume``) finishes whole scenarios, seeds
    and tracks as it goes; within a scenario the converged track's runs come first (the
    longest: a pool of workers then ends with short runs)."""
    by_scenario: list[dict[str, list[RunSpec]]] = []
    skipped: list[str] = []
    names = list(suite.scenarios or available_scenarios())

    def rank(name: str) -> int:  # sorted is stable: the given order within a rank
        scenario = get_scenario(name)
        return 0 if scenario.headline else 2 if scenario.exploited else 1

    for scenario_name in sorted(names, key=rank):
        scenario = get_scenario(scenario_name)
        runs: dict[str, list[RunSpec]] = {track: [] for track in TRACKS}
        by_scenario.append(runs)
        agents = suite.agents or benchmarked(scenario.role)
        chosen = scenario.exploited and suite.agents is None  # the suite picks the pursuers
        for track, agent in product(suite.tracks, agents):
            cls = agent_class(agent)
            if track == "converged" and not (suite.converged_everywhere or scenario.headline):
                continue
            if suite.agents is None and track not in cls.benchmark_tracks:
                continue  # as benchmark_roles: the suites' own choice; a named agent runs
            if chosen and not suite.best_response_learners and cls.training != "none":
                continue  # the suite's choice: best responses to the fixed laws only
            label = f"{agent} x {scenario_name}" + (f" ({track})" if track != "paper" else "")
            reason = compatible(agent, scenario)
            if reason:
                if track == suite.tracks[0]:
                    skipped.append(f"{label}: {reason}")
                continue
            reason = on_track(agent, scenario, track)
            if reason:
                if cls.training != "none":  # a fixed law: its paper run
                    skipped.append(f"{label}: {reason}")
                continue
            if chosen and not suite.best_response_unbatched and not cls.batched:
                if track == suite.tracks[0]:
                    skipped.append(f"{label}: {SLOW_BEST_RESPONSE}")
                continue
            for seed in suite.seeds:
                fixed = cls.training == "none" and not scenario.opponent_learns()
                if fixed and seed != suite.seeds[0]:
                    continue  # a fixed law against a fixed law: every seed gives the same record
                runs[track].append(_spec(suite, agent, scenario_name, seed, track, cache))
    return [spec for runs in by_scenario for spec in runs["converged"] + runs["paper"]], skipped


def _spec(suite: Suite, agent: str, scenario: str, seed: int, track: str, cache: str) -> RunSpec:
    """The run of ``agent`` in ``scenario`` with ``seed`` on ``track``."""
    if track == "paper":
        return RunSpec(
            agent,
            scenario,
            seed,
            suite.budget,
            suite.n_eval,
            suite.curve_every,
            suite.curve_games,
            cache,
        )
    declared = agent_class(agent).converged
    if declared is None:
        raise ValueError(f"{agent} declares no converged budget (agents.tracks.Converged)")
    steps = suite.steps or declared.env_steps
    every = -(-steps // declared.curve_points) if declared.curve_points else 0
    return RunSpec(
        agent, scenario, seed, steps, suite.n_eval, every, suite.curve_games, cache, track
    )
