"""One benchmark run: train an agent (if it learns) in a scenario with a seed, then evaluate it
on the scenario's fixed evaluation starts. Pure of the executor: the same spec gives the
same record on any machine."""

from __future__ import annotations

import time
import traceback
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from agents.base import Agent
from agents.registry import agent_class, make_agent
from agents.tracks import TRACKS
from agents.training import TrainingReport, train_online
from benchmarks.evaluate import play, summarise, time_ratios, trajectory
from benchmarks.records import run_key
from benchmarks.saving import agent_files, save_agents
from benchmarks.scenarios import Scenario, function_name, get_scenario
from benchmarks.start_sets import StartDraw, draw_start_set, start_set
from twocars.config import make_config
from twocars.io import finite_or_none
from twocars.starts import NAMED_STARTS, Start

__all__ = [
    "DISTURBANCES",
    "EVAL_SEED",
    "RunSpec",
    "StartDraw",
    "compatible",
    "draw_start_set",
    "execute",
    "self_play",
    "start_set",
    "trains",
]

EVAL_SEED = 2010
"""Seed of every scenario's evaluation starts; training starts use seed 1000 + run seed."""

DISTURBANCES: dict[str, dict[str, Any]] = {
    "camera noise": {"position_noise": 1.0, "heading_noise": 0.05},
    "jittered steps": {"dt_jitter": 0.02},
    "lost packets": {"packet_loss": 0.05},
    "actuator lag": {"actuator_lag": True},
    "experiment": make_config("experiment").to_dict(),
}
"""Robustness (scenarios declaring it): the agents, trained without disturbances, evaluated
under each disturbance alone and under the whole ``experiment`` preset (eps_dot filter
included)."""


@dataclass(frozen=True)
class RunSpec:
    """What one run does."""

    agent: str
    scenario: str
    seed: int
    budget: int
    """Training budget (for agents that learn): games on the paper track, env-steps on the
    converged one."""
    n_eval: int
    """Evaluation starts."""
    curve_every: int = 0
    """Evaluate every this many training games (env-steps on the converged track; 0: no
    learning curve)."""
    curve_games: int = 50
    """Evaluation starts used for the learning curve (the first of the evaluation set)."""
    cache: str = ""
    """Folder for the start sets shared across runs ('' : no cache)."""
    track: str = "paper"
    """``"paper"`` (the paper's budget, in games) or ``"converged"``: the agent built with
    its declared hyper-parameters and trained for ``budget`` env-steps (``agents.tracks``)."""

    def __post_init__(self) -> None:
        if self.track not in TRACKS:
            raise ValueError(f"unknown track {self.track!r}; valid tracks: {TRACKS}")

    @property
    def run_id(self) -> str:
        run = f"{self.agent.replace(':', '.')}__{self.scenario.replace(':', '.')}__seed{self.seed}"
        return run if self.track == "paper" else f"{run}__{self.track}"

    @property
    def key(self) -> str:
        """What the run computes (the spec without ``cache``), hashed: resume matches on it."""
        return run_key(asdict(self))


def compatible(agent: str, scenario: Scenario) -> str | None:
    """Why ``agent`` is not run in ``scenario`` (None: it is), from what both declare."""
    cls = agent_class(agent)
    reason = cls.unsupported(scenario.config(), scenario.role)
    if reason:
        return reason
    opponent = scenario.opponent_class()
    learning_opponent = opponent.training != "none"
    if learning_opponent and (cls.training == "own") != (opponent.training == "own"):
        return "self-play pairs agents that train alike (online, or in their own loop)"
    if scenario.independent and cls.training == "none":
        return "a fixed law: independent learners are the shared one"
    if scenario.independent and cls.training == "own":
        return "trains in its own loop: independent learners learn side by side online"
    if learning_opponent and cls.needs_opponent == "scripted":
        return "plans against the scripted evader's known path"
    return None


def on_track(agent: str, scenario: Scenario, track: str) -> str | None:
    """Why ``agent`` has no run of its own on ``track`` in ``scenario`` (None: it has). On the
    converged track: a fixed law plays as on the paper track (its record there stands for
    both), and a learner needs a ``converged`` declaration (so does a learning opponent)."""
    if track == "paper":
        return None
    cls = agent_class(agent)
    if cls.training == "none":
        return "a fixed law: the same on both tracks (its paper-track run)"
    if cls.converged is None:
        return "declares no converged budget (agents.tracks.Converged)"
    if scenario.opponent_learns() and scenario.opponent_class().converged is None:
        return f"its learning opponent {scenario.opponent!r} declares no converged budget"
    return None


def build_agent(name: str, config: Any, role: str, track: str) -> Agent:
    """The agent ``name`` for ``role``, with its converged hyper-parameters on that track."""
    cls = agent_class(name)
    if track == "converged":
        if cls.converged is None:
            raise ValueError(f"{name} declares no converged budget (agents.tracks.Converged)")
        return cls(config, role=role, **cls.converged.hyperparameters)
    return cls(config, role=role)


def trains(agent: str, scenario: Scenario) -> bool:
    """Whether a run of ``agent`` in ``scenario`` trains anything (it, or its opponent)."""
    return agent_class(agent).training != "none" or scenario.opponent_learns()


def execute(spec: RunSpec, agents_dir: str = "") -> dict[str, Any]:
    """Run ``spec``; a failure is recorded (status 'failed', the error) rather than raised:
    anything raised but ``KeyboardInterrupt`` (a plug-in's ``SystemExit`` included). The
    record is plain JSON data, a missing figure ``None``. ``agents_dir`` (``--save-agents``):
    every agent the run trained is saved there (``save_agents``), the files named in the
    record's ``agent_files``."""
    record: dict[str, Any] = {
        "run_id": spec.run_id,
        "key": spec.key,
        "spec": asdict(spec),
        "status": "running",
    }
    t_start = time.perf_counter()
    try:
        record.update(_execute(spec, agents_dir))
        record["status"] = "ok"
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # a crashed run must not stop the sweep: it is recorded
        record["status"] = "failed"
        record["error"] = f"{type(err).__name__}: {err}"
        record["traceback"] = traceback.format_exc()
    record["wall_time_s"] = time.perf_counter() - t_start
    return finite_or_none(record)  # as it is written: a missing figure (NaN) is None


CONVERGED_BEST_RESPONSE = (1100, 1_000_000)
"""The best responses of a converged-track pursuer (its budget is its own env-steps, not the
evaders'): the paper's 1100 games for the fuzzy evader and the planner's full search, 1M
env-steps for PPO (its converged track), as ``python -m benchmarks.exploit`` trains them."""
SELF_PLAY_ROUNDS = 3


def self_play(
    agent: Agent,
    co_learners: dict[str, Agent],
    scenario: Scenario,
    spec: RunSpec,
    train: list[Start],
    curve: Any,
) -> TrainingReport:
    """Alternating self-play for agents with their own training loop (PPO against PPO):
    the budget (games, or env-steps on the converged track) in 2 x SELF_PLAY_ROUNDS parts; first the agent against the scenario's
    ``first_opponent``, then each side in turn against the other's current (frozen) policy."""
    config = scenario.config()
    co_agent = next(iter(co_learners.values()))
    if co_agent.training != "own":
        raise ValueError("self-play needs both sides to train in their own loop")
    if scenario.first_opponent is None:
        raise ValueError(f"self-play needs the scenario's first_opponent ({scenario.name})")
    first = scenario.fixed_opponents(config, 20_000 + 100 * spec.seed, scenario.first_opponent)
    mine = scenario.cars(config)
    part = max(1, spec.budget // (2 * SELF_PLAY_ROUNDS))
    steps = part if spec.track == "converged" else None  # else games
    report = TrainingReport()
    for r in range(SELF_PLAY_ROUNDS):
        against_agent = first if r == 0 else co_learners
        for who, against in ((agent, against_agent), (co_agent, dict.fromkeys(mine, agent))):
            some = train[2 * r * part :] if train else []
            step = who.train(part, against, starts=some, seed=1000 + spec.seed, env_steps=steps)
            report.games += step.games
            report.env_steps += step.env_steps
            report.wall_time_s += step.wall_time_s
            if spec.curve_every and who is co_agent:  # both sides have a policy by now
                point = {
                    "games": report.games,
                    "env_steps": report.env_steps,
                    "wall_time_s": report.wall_time_s,
                }
                report.curve.append({**point, **curve(agent)})
    return report


def _execute(spec: RunSpec, agents_dir: str = "") -> dict[str, Any]:
    scenario = get_scenario(spec.scenario)
    config = scenario.config()
    reason = agent_class(spec.agent).unsupported(config, scenario.role)
    if reason:
        raise ValueError(f"{spec.agent} cannot play {spec.scenario}: {reason}")
    converged = spec.track == "converged"
    why = on_track(spec.agent, scenario, spec.track)
    if why:
        raise ValueError(f"{spec.agent} has no {spec.track}-track run in {spec.scenario}: {why}")
    agent = build_agent(spec.agent, config, scenario.role, spec.track)
    agent.seed(spec.seed)
    theirs = scenario.cars(config, scenario.other_role)
    co_learners: dict[str, Agent] = {}
    if scenario.opponent_learns():  # the other side learns too: one agent for its cars
        co_agent = build_agent(scenario.opponent, config, scenario.other_role, spec.track)
        co_agent.seed(10_000 + spec.seed)
        if not converged:
            co_agent.set_budget(spec.budget)
        co_learners = dict.fromkeys(theirs, co_agent)
        opponents: dict[str, Any] = dict(co_learners)
    else:  # a fixed law: an agent for each car
        opponents = dict(scenario.fixed_opponents(config, 20_000 + 100 * spec.seed))
    drawn = draw_start_set(spec.scenario, "eval", EVAL_SEED, spec.n_eval, spec.cache)
    evaluation = drawn.starts
    drivers = scenario.cars(config)
    evaders = [a for a in config.agents if a.startswith("evader")]
    own: dict[str, Any] = dict.fromkeys(drivers, agent)  # shared parameters by default
    if scenario.independent:  # one learner per car, learning side by side
        for k, car in enumerate(drivers[1:], start=1):
            own[car] = make_agent(spec.agent, config, role=scenario.role)
            own[car].seed(spec.seed * 100 + k)
        co_learners = {**co_learners, **{car: own[car] for car in drivers[1:]}}

    def policies() -> dict[str, Any]:
        return {**opponents, **own}

    def curve_point(_: Any) -> dict[str, float]:
        games = play(config, policies(), evaluation[: spec.curve_games])
        return summarise(games, evaders)

    result: dict[str, Any] = {
        "training": None,
        "reference": {
            "solver": function_name(scenario.reference),
            "agent": scenario.reference_agent,
            "note": scenario.reference_note,
        },
        "starts": drawn.summary(scenario),
    }
    if converged and spec.budget > 0:  # env-steps from the sampler's starts, the curve inside
        if co_learners:
            report = self_play(agent, co_learners, scenario, spec, [], curve_point)
        else:
            report = agent.train(
                0, opponents, seed=1000 + spec.seed, env_steps=spec.budget,
                evaluate=curve_point if spec.curve_every else None,
                evaluate_every=spec.curve_every,
            )  # fmt: skip
        result["training"] = report.as_dict()
    elif (agent.training != "none" or co_learners) and spec.budget > 0:
        agent.set_budget(spec.budget)
        t0 = time.perf_counter()
        train = start_set(spec.scenario, "train", 1000 + spec.seed, spec.budget, spec.cache)
        starts_time = time.perf_counter() - t0
        if agent.training == "own" and co_learners:  # alternating self-play
            report = self_play(agent, co_learners, scenario, spec, train, curve_point)
        elif agent.training == "own":  # e.g. PPO: SB3's loop
            report = agent.train(spec.budget, opponents, starts=train, seed=1000 + spec.seed)
            if spec.curve_every:
                report.curve.append({"games": spec.budget, **curve_point(agent)})
        elif agent.training == "online":  # with any co-learner at the same time
            for other_agent in {id(a): a for a in co_learners.values()}.values():
                other_agent.set_budget(spec.budget)
            report = train_online(
                agent, config, spec.budget, spec.seed, opponents,
                learners=drivers[:1] if scenario.independent else drivers, starts=train,
                evaluate_every=spec.curve_every, evaluate=curve_point if spec.curve_every else None,
                co_learners=co_learners,
            )  # fmt: skip
        else:  # a fixed law: only the other side learns, against it
            co_agent = next(iter(co_learners.values()))
            report = train_online(
                co_agent, config, spec.budget, spec.seed, dict.fromkeys(drivers, agent),
                learners=list(co_learners), starts=train, evaluate_every=spec.curve_every,
                evaluate=curve_point if spec.curve_every else None,
            )  # fmt: skip
        report.starts_time_s = starts_time
        result["training"] = report.as_dict()
    t0 = time.perf_counter()
    games = play(config, policies(), evaluation)
    metrics: dict[str, Any] = summarise(games, evaders)
    best = drawn.reference  # (drawn with the evaluation starts, cached with them)
    ratios = time_ratios(games, best) if best is not None else []
    metrics["mean_time_ratio"] = float(np.mean(ratios)) if ratios else float("nan")
    metrics["eval_wall_time_s"] = time.perf_counter() - t0
    metrics["train_wall_time_s"] = result["training"]["wall_time_s"] if result["training"] else 0.0
    metrics["env_steps"] = result["training"]["env_steps"] if result["training"] else 0
    result["metrics"] = metrics
    if agents_dir and result["training"] is not None:
        own_learners = {car: a for car, a in own.items() if a is not agent}
        result["agent_files"] = save_agents(
            agents_dir, agent_files(spec.run_id, {**co_learners, **own_learners}, agent)
        )
    if scenario.exploited:  # the pursuer frozen, evaders trained against it
        from benchmarks.exploit import best_response_metrics

        pursuer = policies()["pursuer_0"]
        budget: tuple[int, int | None] = (spec.budget, None)  # the paper track: its games
        if spec.track != "paper":
            budget = CONVERGED_BEST_RESPONSE
        t1 = time.perf_counter()
        found = best_response_metrics(scenario, config, pursuer, spec.seed, evaluation, *budget)
        result["exploit"] = {  # which candidate won, each one's rate and seconds, the whole's
            key: found.pop(key) for key in ("learner", "candidates") if key in found
        } | {"time_s": time.perf_counter() - t1}
        metrics.update(found)
    if scenario.robustness:
        result["robustness"] = {}
        for label, overrides in DISTURBANCES.items():
            disturbed = config.replace(**overrides)
            played = play(disturbed, policies(), evaluation)
            figures = summarise(played, evaders)
            ratios = time_ratios(played, best) if best is not None else []
            figures["mean_time_ratio"] = float(np.mean(ratios)) if ratios else float("nan")
            result["robustness"][label] = figures
    if scenario.test_start is not None:  # the scenario's test start, for the trajectory plot
        t = trajectory(config, policies(), NAMED_STARTS[scenario.test_start])
        result["test_start"] = {
            "paths": {a: p.round(3).tolist() for a, p in t["paths"].items()},
            "outcome": t["final"]["pursuer_0"]["outcome"],
            "point": list(t["final"]["pursuer_0"]["point"]),
            "time": t["final"]["pursuer_0"]["time"],
        }
    return result
