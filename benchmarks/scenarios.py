"""The benchmark's scenarios, as data: a game, the side benchmarked, its opponent, how starts
are drawn, the reference times and a test start. The runner and the report read only these
fields; a new scenario is one ``Scenario`` entry here, or a plug-in:

- ``--scenarios mymodule:my_scenario`` names a ``Scenario`` object of an importable module;
- ``register_scenario(Scenario(...))`` makes one available by its name in this process;
- an installed package declares them in the ``twocars.scenarios`` entry-point group::

    [project.entry-points."twocars.scenarios"]
    my_scenario = "mypackage.scenarios:my_scenario"

Functions (``start_filter``, ``reference``) are given as ``"module:function"`` specs (or the
functions themselves), imported when used. Naming a module imports it, which runs its code:
a plug-in's by design.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from agents.base import ROLES, Agent
from agents.registry import agent_class, entry_point_specs, import_spec, make_agent
from twocars.config import GameConfig, make_config
from twocars.starts import NAMED_STARTS, Start, StartFilter

ENTRY_POINT_GROUP = "twocars.scenarios"
CAPTURABLE = "baselines.optimal:capturable"
"""Condition 3: starts the time-optimal pursuer captures before the evader reaches the target."""
WINNABLE = "baselines.team:winnable"
"""Condition 3 for N players: starts on which the pursuers' best routes capture every
evader before it reaches the target."""
OPTIMAL = "benchmarks.scenarios:optimal_time"
"""The time-optimal capture time against the paper's target-seeking evader(s)."""
Function = str | Callable[..., Any]
"""A ``"module:function"`` spec, or the function."""


def optimal_time(config: GameConfig, start: Start) -> float:
    """The time-optimal capture time (s; inf if none) from a start of the paper's game, the
    evaders seeking the target: 1v1, the optimal interception
    (``baselines.optimal.solve_start``); with more cars, the last capture when the ``optimal``
    agent plays the pursuers' best routes (``baselines.team``) in the game (``played_time``).
    Playing them counts the captures a pursuer makes on its way to another evader, which
    the plan's own time (``solve_team(...).time``, an upper bound) does not."""
    if config.n_pursuers == 1 and config.n_evaders == 1:
        from baselines.optimal import solve_start

        return solve_start(config, start).time
    return played_time(config, start, "optimal")


def played_time(config: GameConfig, start: Start, agent: str) -> float:
    """The last capture (s; inf if some evader is not captured) of the game from ``start``
    in which ``agent`` drives every pursuer against the scripted evaders of the game
    (``twocars.policies.default_evader``)."""
    import twocars
    from agents.loop import play_game
    from benchmarks.evaluate import game_time
    from twocars.policies import default_evader

    pursuer = make_agent(agent, config, role="pursuer")
    evader = default_evader(config)
    drivers = {a: pursuer if a.startswith("pursuer") else evader for a in config.agents}
    return game_time(play_game(twocars.parallel_env(config=config), drivers, start, seed=0))


def load_function(spec: Function) -> Callable[..., Any]:
    """The function a ``"module:function"`` spec names (``ValueError`` if it cannot)."""
    if callable(spec):
        return spec
    module_name, _, attr = str(spec).partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"cannot import {spec!r}: {err}") from err
    if not callable(obj):
        raise ValueError(f"{spec!r} is not a function")
    return obj


def function_name(spec: Function | None) -> str | None:
    """A function spec as text (``"module:function"``), for hashes and messages."""
    if spec is None or isinstance(spec, str):
        return spec
    return f"{spec.__module__}:{spec.__qualname__}"


@dataclass(frozen=True)
class Scenario:
    """One game of the benchmark."""

    name: str
    description: str
    preset: str = "paper"
    """The game: a preset of ``twocars.config`` ..."""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """... with these config fields changed."""
    role: str = "pursuer"
    """The side the benchmarked agent drives (every car of it, shared parameters)."""
    opponent: str = "seek_target"
    """The agent driving the other side (a registered name or ``"module:Class"``). A fixed
    law (``training = "none"``) drives each car of it; a learning one drives them all and
    learns at the same time (online), or in turns with the benchmarked agent when both
    train in their own loop (self-play)."""
    first_opponent: str | None = None
    """Self-play: the fixed agent the benchmarked one trains against in the first round,
    before the learning opponent has a policy."""
    start_filter: Function | None = None
    """The condition every start meets (``twocars.starts.StartFilter``; None: the seeded
    sampler's starts as drawn)."""
    reference: Function | None = None
    """The solver giving each evaluation start's best capture time (of the last evader),
    ``f(config, start) -> seconds`` (the metric ``mean_time_ratio``); None: no reference."""
    reference_agent: str | None = None
    """The agent whose play the reference is (it captures every evader of the scenario's
    starts at the reference's times; tested), or whose measured times are the yardstick."""
    reference_note: str = ""
    """What the reference is, in a sentence the report shows beside the scenario (without a
    reference: why there is none)."""
    test_start: str | None = None
    """A named start (``twocars.starts.NAMED_STARTS``) whose game each record keeps for the
    trajectory plot; None: none."""
    robustness: bool = False
    """Also evaluate under each disturbance of ``benchmarks.runner.DISTURBANCES``."""
    independent: bool = False
    """Each car of the agent's side gets a learner of its own (default: shared parameters)."""
    headline: bool = False
    """The benchmark's headline game: the default suite runs both tracks on it (the
    converged one only here; ``--suite full`` runs it on every scenario)."""
    exploited: bool = False
    """Also train (or plan) evaders against the benchmarked pursuer, frozen, once it is evaluated
    (``benchmarks.exploit``): its capture rate against the best one found, and its
    exploitability (the drop from the capture rate against the scenario's evader). 1v1."""

    def __post_init__(self) -> None:
        for key in ("name", "description", "preset", "opponent"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise ValueError(f"Scenario.{key} must be a non-empty string")
        if self.role not in ROLES:
            raise ValueError(f"Scenario.role must be one of {ROLES}, got {self.role!r}")
        if self.reference is not None and self.reference_agent is None:
            raise ValueError(
                "Scenario.reference needs its reference_agent: the agent that plays it (the "
                "benchmark checks it captures on the scenario's starts)"
            )
        if self.test_start is not None and self.test_start not in NAMED_STARTS:
            raise ValueError(
                f"Scenario.test_start must be one of {sorted(NAMED_STARTS)}, got {self.test_start!r}"
            )
        if self.exploited and (self.role != "pursuer" or self.opponent_learns()):
            raise ValueError("Scenario.exploited evaluates a pursuer against a fixed evader")
        object.__setattr__(self, "overrides", dict(self.overrides))

    @property
    def other_role(self) -> str:
        """The opponent's side."""
        return "evader" if self.role == "pursuer" else "pursuer"

    def config(self) -> GameConfig:
        return make_config(self.preset, **self.overrides)

    def cars(self, config: GameConfig, role: str | None = None) -> list[str]:
        """The cars of ``role`` (default: the benchmarked side) in ``config``."""
        role = role or self.role
        return [a for a in config.agents if a.startswith(role)]

    def opponent_class(self) -> type[Agent]:
        return agent_class(self.opponent)

    def opponent_learns(self) -> bool:
        """Whether the opponent trains (a co-learner) rather than being a fixed law."""
        return self.opponent_class().training != "none"

    def fixed_opponents(
        self, config: GameConfig, seed: int, name: str | None = None
    ) -> dict[str, Agent]:
        """An agent ``name`` (default: ``opponent``, a fixed law) for each car of the other
        side, car k seeded with ``seed + k``."""
        name = name or self.opponent
        out: dict[str, Agent] = {}
        for k, car in enumerate(self.cars(config, self.other_role)):
            out[car] = make_agent(name, config, role=self.other_role)
            out[car].seed(seed + k)
        return out

    def filter(self) -> StartFilter | None:
        """The start filter as a function (None: no filter)."""
        return None if self.start_filter is None else load_function(self.start_filter)

    def reference_times(self, starts: list[Start]) -> list[float] | None:
        """The reference's best time for each start (None: the scenario has no reference)."""
        if self.reference is None:
            return None
        solve, config = load_function(self.reference), self.config()
        return [float(solve(config, s)) for s in starts]


SCRIPTED_ONLY = (
    "none: the solver predicts the scripted target-seeking evader, whose optimal times this "
    "evader need not allow (a learner can beat them: PPO self-play came in at 0.99 of them)"
)
TEAM_NOTE = (
    "the pursuers' best routes, each taking one evader or two in turn by time-optimal "
    "interceptions (baselines.team), played by the optimal agent: the time of the last capture"
)
BUILTIN = (
    Scenario(
        "paper_1v1",
        "the paper's game: one pursuer against the target-seeking evader, capturable starts",
        start_filter=CAPTURABLE,
        reference=OPTIMAL,
        reference_agent="optimal",
        reference_note="the time-optimal interception of the target-seeking evader "
        "(baselines.optimal, exact in the game's steps)",
        test_start="paper_test",
        robustness=True,
        headline=True,
    ),
    Scenario(
        "learning_evader",
        "the paper's game against a fuzzy actor-critic evader learning at the same time",
        opponent="facl",
        start_filter=CAPTURABLE,
        reference_note=SCRIPTED_ONLY,
    ),
    Scenario(
        "ppo_self_play",
        "PPO against a PPO evader, alternating: each side trains against the other's policy",
        opponent="ppo",
        first_opponent="seek_target",
        start_filter=CAPTURABLE,
        reference_note=SCRIPTED_ONLY,
    ),
    Scenario(
        "classic_1v1",
        "the classic game of two cars (no target) against the wall-aware evader: it flees "
        "along the line of sight, swerves into the pursuer's turning circle when it is close "
        "and never leaves the arena; starts from which it can stay in",
        preset="classic",
        opponent="evade",
        start_filter="twocars.evasion:room_to_stay",
        reference_note="none: against an evader that reacts, the least capture time is the "
        "value of a differential game (the game of two cars), which no solver here computes; "
        "the pursuers compare by capture rate and time (pn's as a yardstick)",
    ),
    Scenario(
        "pursuit_2v1",
        "two pursuers (shared parameters) against one target-seeking evader, winnable starts",
        overrides={"n_pursuers": 2},
        start_filter=WINNABLE,
        reference=OPTIMAL,
        reference_agent="optimal",
        reference_note=TEAM_NOTE,
    ),
    Scenario(
        "pursuit_2v1_independent",
        "two pursuers learning independently (a learner each) against one evader, winnable starts",
        overrides={"n_pursuers": 2},
        independent=True,
        start_filter=WINNABLE,
        reference=OPTIMAL,
        reference_agent="optimal",
        reference_note=TEAM_NOTE,
    ),
    Scenario(
        "pursuit_3v2",
        "three pursuers (shared parameters) against two target-seeking evaders, winnable starts",
        overrides={"n_pursuers": 3, "n_evaders": 2},
        start_filter=WINNABLE,
        reference=OPTIMAL,
        reference_agent="optimal",
        reference_note=TEAM_NOTE,
    ),
    Scenario(
        "paper_1v1_swerve",
        "the paper's game against the swerving evader (it dodges into the pursuer's turning "
        "circle when close), from the paper's capturable starts",
        opponent="swerve",
        start_filter=CAPTURABLE,
        reference_note="none: the solver predicts the target-seeking evader; against the "
        "swerving one captures can beat its times",
        test_start="paper_test",
    ),
    Scenario(
        "best_response",
        "the paper's game, then the pursuer frozen and evaders trained or planned to beat it "
        "(PPO, the fuzzy actor-critic, and a planner told the start that searches a steering "
        "plan per start against the known pursuer; the best kept): its exploitability",
        start_filter=CAPTURABLE,
        reference=OPTIMAL,
        reference_agent="optimal",
        reference_note="the time-optimal interception of the target-seeking evader; the best "
        "response found is a lower bound on the pursuer's exploitability",
        exploited=True,
    ),
)
SCENARIOS: dict[str, Scenario] = {}
"""The registered scenarios by name (the built-in ones first)."""
_LOADED: dict[str, Scenario] = {}


def register_scenario(scenario: Scenario) -> Scenario:
    """Make ``scenario`` available by its name (one scenario per name)."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"register_scenario takes a Scenario, got {scenario!r}")
    existing = SCENARIOS.get(scenario.name)
    if existing is not None and existing != scenario:
        raise ValueError(f"scenario name {scenario.name!r} is already registered")
    SCENARIOS[scenario.name] = scenario
    return scenario


for _scenario in BUILTIN:
    register_scenario(_scenario)


def _entry_points() -> dict[str, str]:
    return entry_point_specs(ENTRY_POINT_GROUP)


def _load_spec(spec: str) -> Scenario:
    obj = import_spec(spec, "scenario")
    if not isinstance(obj, Scenario):
        raise ValueError(f"{spec!r} is not a benchmarks.scenarios.Scenario")
    return obj


def available_scenarios() -> list[str]:
    """Every scenario name: the registered ones in order, then installed entry points."""
    return [*SCENARIOS, *sorted(set(_entry_points()) - set(SCENARIOS))]


def get_scenario(name: str) -> Scenario:
    """The scenario of a registered name, an entry point or a ``"module:name"`` spec."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    if name not in _LOADED:
        plugins = _entry_points()
        if name in plugins:
            _LOADED[name] = _load_spec(plugins[name])
        elif ":" in name:
            _LOADED[name] = _load_spec(name)
        else:
            raise ValueError(
                f"unknown scenario {name!r}; valid scenarios: {available_scenarios()} "
                "or 'module:name'"
            )
    return _LOADED[name]
