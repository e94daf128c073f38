"""A less exploitable pursuer: PPO trained against a growing population of best responses
(PSRO-style), its exploitability measured round by round (``benchmarks.exploit``).

    python -m benchmarks.exploit --population 3 [--ppo-steps 1000000] [--n-eval 300]
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from agents.registry import make_agent
from agents.training import draw_starts
from baselines.ppo import PPOAgent
from benchmarks.exploit import capturable_filter, rates, train_evader
from benchmarks.search_evader import SearchBudget, SearchEvader
from twocars.config import make_config
from twocars.io import write_json_atomic
from twocars.policies import Policy, default_evader

PPO_PURSUER: dict[str, Any] = {**dict(PPOAgent.converged.hyperparameters), "steps_per_game": 1}
"""The population-trained pursuer: the converged track's PPO (``baselines.ppo``)."""


def population(
    out: str | Path,
    rounds: int = 3,
    seed: int = 0,
    pursuer_steps: int = 300_000,
    first_steps: int = PPOAgent.converged.env_steps if PPOAgent.converged else 1_000_000,
    ppo_steps: int = 1_000_000,
    n_eval: int = 300,
    search: SearchBudget | None = None,
) -> dict[str, Any]:
    """A pursuer trained against a growing population of best responses (PSRO-style): round
    0 trains a PPO pursuer (the converged track's settings, ``first_steps``) against the
    scripted evader; each round then fits a best response
    (PPO, ``PPO_EVADER``) to the current pursuer, adds it to the pool and trains the pursuer
    ``pursuer_steps`` more env-steps against the pool (each member in turn, an equal share).
    Reports, round by round, the pursuer's capture rate on held-out capturable starts against
    the scripted evader and against the round's best response: the stronger of the PPO one
    and the planning one (``benchmarks.search_evader``, searched on those starts; it joins
    no pool: its plans are per start); writes ``population.json``."""
    config = make_config()
    accept = capturable_filter()
    held_out = draw_starts(config, n_eval, 7_000_000, accept)
    pursuer = make_agent("ppo", config, **PPO_PURSUER)
    pursuer.seed(seed)
    scripted = default_evader(config)
    pool: list[Policy] = [scripted]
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
        if k == rounds:
            break
        pool.append(evader)
        share = max(1, pursuer_steps // len(pool))
        for member in pool:
            pursuer.train(share, {"evader_0": member})
    result = {"rounds": rows, "seed": seed, "pursuer_steps": pursuer_steps,
              "ppo_steps": ppo_steps, "n_eval": n_eval}  # fmt: skip
    Path(out).mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(out) / "population.json", result)
    pursuer.save(Path(out) / "population_pursuer.npz")
    return result
