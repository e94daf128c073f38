"""A less exploitable pursuer: PPO trained against a growing population of best responses
(PSRO-style: PPO evaders and planners, the planners' plans followed on batched arenas,
``benchmarks.plan_follower``), its exploitability measured round by round beside
proportional navigation's on the same starts (``benchmarks.exploit``).

    python -m benchmarks.exploit --population 3 [--seeds 0,1,2] [--ppo-steps 1000000] [--n-eval 300]
                                 [--config pursuer_turn_rate=0.3]  # a variant of the game

Each seed writes ``<out>/seed<k>/population.json``; ``summarise(out)`` (run after each seed,
so seeds run as separate processes into one folder merge) writes ``<out>/summary.json``:
per round, the population pursuer's capture rate against its best response over the seeds
found, beside the reference's against its own, each with a BCa interval over the seeds;
``benchmarks.population_figure`` draws them.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from agents.registry import make_agent
from agents.training import draw_starts
from baselines.ppo import PPOAgent
from benchmarks.exploit import capturable_filter, rates, train_evader
from benchmarks.plan_follower import PlanFollower
from benchmarks.search_evader import SearchBudget, SearchEvader
from benchmarks.stats import aggregate
from twocars.config import make_config, parse_overrides
from twocars.io import write_json_atomic
from twocars.policies import Policy, default_evader
from twocars.starts import Start

_TRACK = PPOAgent.converged
FIRST_STEPS = _TRACK.env_steps if _TRACK else 1_000_000
"""Round 0's env-steps against the scripted evader: the converged track's."""
PPO_PURSUER: dict[str, Any] = {
    **dict(_TRACK.hyperparameters if _TRACK else {}),
    "steps_per_game": 1,
}
"""The population-trained pursuer: the converged track's PPO (``baselines.ppo``)."""


def population(
    out: str | Path,
    rounds: int = 3,
    seed: int = 0,
    pursuer_steps: int = 300_000,
    first_steps: int = FIRST_STEPS,
    ppo_steps: int = 1_000_000,
    n_eval: int = 300,
    search: SearchBudget | None = None,
    n_plan: int = 512,
    reference: str = "pn",
    pursuer_kind: str = "ppo",
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A pursuer trained against a growing population of best responses (PSRO-style): round
    0 trains a PPO pursuer (the converged track's settings, ``first_steps``) against the
    scripted evader; each round then fits two best responses to the current pursuer -- PPO
    (``PPO_EVADER``) and the planner (``benchmarks.search_evader``), searched on ``n_plan``
    training starts of its own and followed on batched arenas (``PlanFollower``) -- adds
    both to the pool and trains the pursuer ``pursuer_steps`` more env-steps against the
    pool (each member in turn, an equal share; a planner's share from its planned starts).
    Reports, round by round, the pursuer's capture rate on held-out capturable starts (never
    planned on or trained from) against the scripted evader and against the round's best
    response (the stronger of a PPO one and a planner searched on those starts), beside
    ``reference``'s (a fixed law) against its own planner on the same starts; writes
    ``population.json`` (after every round) and the pursuer. ``pursuer_kind`` "ppo_residual"
    trains PPO's correction to pn instead (``baselines.ppo_residual``: round 0 is pn's play
    plus what ``first_steps`` against the scripted evader change). ``overrides``: the game's
    config changed from the paper's (e.g. ``{"pursuer_turn_rate": 0.3}``, a pursuer that can
    turn around inside the arena), recorded as ``config``."""
    overrides = dict(overrides or {})
    config = make_config(**overrides)
    accept = capturable_filter()
    held_out = draw_starts(config, n_eval, 7_000_000, accept)
    planned = draw_starts(config, n_plan, 8_000_000 + seed, accept)  # the pool's planners'
    scripted = default_evader(config)
    law = make_agent(reference, config)
    reference_planner = SearchEvader(config, law, scripted, search, seed=seed)
    reference_planner.plan(held_out)
    reference_rates = {
        "scripted": rates(config, law, scripted, held_out)["capture_rate"],
        "best_response": rates(config, law, reference_planner, held_out)["capture_rate"],
    }
    print(f"{reference}: capture {reference_rates['scripted']:.3f} against the scripted "
          f"evader, {reference_rates['best_response']:.3f} against its planner")  # fmt: skip
    result = {"seed": seed, "pursuer": pursuer_kind, "first_steps": first_steps,
              "pursuer_steps": pursuer_steps, "ppo_steps": ppo_steps,
              "n_eval": n_eval, "n_plan": n_plan, "config": overrides,
              "reference": {"pursuer": reference, **reference_rates}}  # fmt: skip
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    pursuer = make_agent(pursuer_kind, config, **PPO_PURSUER)
    pursuer.seed(seed)
    pool: list[tuple[Policy, list[Start]]] = [(scripted, [])]
    rows = []
    pursuer.train(first_steps, {"evader_0": scripted})
    for k in range(rounds + 1):
        t0 = time.perf_counter()
        evader, _ = train_evader("ppo", config, pursuer, seed + 100 * k, ppo_steps, 1)
        planner = SearchEvader(config, pursuer, scripted, search, seed=seed + 100 * k)
        planner.plan(held_out)  # the planning best response, on the starts it is judged on
        against = rates(config, pursuer, scripted, held_out)["capture_rate"]
        by = {kind: rates(config, pursuer, e, held_out)["capture_rate"]
              for kind, e in (("ppo", evader), ("search", planner))}  # fmt: skip
        found = min(by.values())
        rows.append(
            {"round": k, "pool": len(pool), "scripted": against, "best_response": found,
             "best_response_by": by, "exploitability": against - found,
             "best_response_s": time.perf_counter() - t0}
        )  # fmt: skip
        print(f"round {k}: capture {against:.3f} against the scripted evader, {found:.3f} "
              f"against its best response (ppo {by['ppo']:.3f}, search {by['search']:.3f})")  # fmt: skip
        write_json_atomic(folder / "population.json", {**result, "rounds": rows})  # so far
        if k == rounds:
            break
        follower = SearchEvader(config, pursuer, scripted, search, seed=seed + 100 * k + 1)
        follower.plan(planned)  # a planner of its own, on the pool's starts
        pool += [(evader, []), (PlanFollower(follower), planned)]
        share = max(1, pursuer_steps // len(pool))
        for member, starts in pool:  # a planner's games from its planned starts only
            cycle = starts * (share // len(starts) + 1) if starts else []
            pursuer.train(share, {"evader_0": member}, starts=cycle)
    write_json_atomic(folder / "population.json", {**result, "rounds": rows})
    pursuer.save(folder / "population_pursuer.npz")
    return {**result, "rounds": rows}


def summarise(out: str | Path) -> dict[str, Any]:
    """Every ``seed<k>/population.json`` under ``out``, merged: per round, the capture rates
    against the scripted evader and against the best response, the exploitability, and the
    reference's against its own best response, each over the seeds (``aggregate``: mean, 95%
    BCa interval, per-seed values); writes ``summary.json``. Seeds run with other settings
    are refused."""
    found = sorted(Path(out).glob("seed*/population.json"))
    results = [json.loads(p.read_text()) for p in found]
    if not results:
        raise FileNotFoundError(f"no seed*/population.json under {out}")
    keys = ("pursuer", "first_steps", "pursuer_steps", "ppo_steps", "n_eval", "n_plan", "config")
    old: dict[str, Any] = {"pursuer": "ppo", "first_steps": FIRST_STEPS, "config": {}}
    settings = {
        tuple(json.dumps(r.get(k, old.get(k)), sort_keys=True) for k in keys) for r in results
    }
    if len(settings) > 1:
        raise ValueError(f"the seeds under {out} ran with different settings {keys}: {settings}")
    rounds = min(len(r["rounds"]) for r in results)
    per_round = [
        {"round": k, **{
            key: aggregate([r["rounds"][k][key] for r in results])
            for key in ("scripted", "best_response", "exploitability")
        }}
        for k in range(rounds)
    ]  # fmt: skip
    reference = {
        key: aggregate([r["reference"][key] for r in results])
        for key in ("scripted", "best_response")
    }
    summary = {
        "seeds": [r["seed"] for r in results], "reference": results[0]["reference"]["pursuer"],
        "reference_rates": reference, "rounds": per_round,
        **{k: results[0].get(k, old.get(k)) for k in keys},
    }  # fmt: skip
    write_json_atomic(Path(out) / "summary.json", summary)
    return summary


def population_arguments(parser: argparse.ArgumentParser) -> None:
    """``benchmarks.exploit``'s options for ``--population`` (its others: ``--seeds``,
    ``--n-eval``, ``--ppo-steps``, the search's budget, ``--out``)."""
    parser.add_argument(
        "--population", type=int, default=0, metavar="ROUNDS",
        help="instead: train a pursuer against a growing pool of best responses",
    )  # fmt: skip
    parser.add_argument(
        "--population-pursuer", choices=("ppo", "ppo_residual"), default="ppo",
        help="--population's pursuer: PPO, or PPO's correction to pn (baselines.ppo_residual)",
    )  # fmt: skip
    parser.add_argument(
        "--pursuer-steps", type=int, default=300_000,
        help="--population: the pursuer's env-steps against the pool each round",
    )  # fmt: skip
    parser.add_argument(
        "--first-steps", type=int, default=None,
        help="--population's round-0 env-steps against the scripted evader (default: the "
        "converged track's, 1M)",
    )  # fmt: skip
    config_argument(parser)


def config_argument(parser: argparse.ArgumentParser) -> None:
    """``--config KEY=VALUE`` (repeatable): a field of the game's config changed from the
    paper's, e.g. ``pursuer_turn_rate=0.3``; read by ``config_overrides``."""
    parser.add_argument(
        "--config", action="append", default=[], metavar="KEY=VALUE",
        help="a field of the game's config changed from the paper's, e.g. "
        "pursuer_turn_rate=0.3 (repeat for several)",
    )  # fmt: skip


def config_overrides(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """``--config``'s overrides (``twocars.config.parse_overrides``); a bad one is a
    ``parser.error`` naming it."""
    try:
        return parse_overrides(args.config)
    except ValueError as err:
        parser.error(str(err))


def population_from(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    search: SearchBudget,
    seeds: list[int],
) -> dict[str, Any]:
    """Run ``--population`` for each seed into one folder; the merged summary."""
    folder = Path(args.out or "results/exploit_population")
    if min(1 if args.first_steps is None else args.first_steps, args.pursuer_steps) < 1:
        parser.error("--first-steps and --pursuer-steps must be >= 1")
    overrides = config_overrides(parser, args)
    first = {} if args.first_steps is None else {"first_steps": args.first_steps}
    for seed in seeds:  # (seeds in separate processes into one --out merge too)
        population(folder / f"seed{seed}", args.population, seed, ppo_steps=args.ppo_steps,
                   n_eval=args.n_eval, search=search, pursuer_kind=args.population_pursuer,
                   pursuer_steps=args.pursuer_steps, overrides=overrides,
                   **first)  # fmt: skip
        summary = summarise(folder)
    return summary
