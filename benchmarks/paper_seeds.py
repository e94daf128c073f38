"""The paper suite over seeds: training, evaluation, spreads, the sigma x terminal
sensitivity table (``python -m benchmarks.paper --sensitivity``) and summary.csv."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import twocars
from agents.facl import FACL, TABLE_3, TABLE_4
from agents.registry import make_agent
from agents.training import draw_starts, train_online
from baselines.optimal import capturable, solve_start
from benchmarks.evaluate import evaluation_starts, play, summarise, time_ratios, trajectory
from twocars.config import GameConfig
from twocars.io import write_bytes_atomic, write_json_atomic
from twocars.policies import seek_target

LEARNERS = ("facl", "facl_improved")


PAPER_POINT = (129.0, 110.0)
"""The paper's learned interception point from the test start (Fig. 22)."""

HIT_RADIUS = 10.0
"""A seed "hits" when its test-start capture point is within this many px of PAPER_POINT."""

DEFAULT_SEEDS = tuple(range(1, 11))
"""The paper suite's seeds: seed s trains with agent seed s on training starts seed 1 + s."""

SIGMAS = (0.1, 0.2, 0.5, 1.0, 2.0)
TERMINALS = ("bootstrap", "zero")


def _budget(games: int | None) -> dict[str, Any]:
    if games is None:
        return {}
    return {"critic_games": max(1, games // 11), "games": games - max(1, games // 11)}


def train_seed_starts(cfg: GameConfig, seed: int, games: int) -> list[Any]:
    """The capturable training starts of seed ``seed`` (seed 1 + s, as ``--seeds s``)."""
    return draw_starts(cfg, games, 1 + seed, capturable)


def train(
    name: str, cfg: GameConfig, seed: int, starts: list[Any], games: int | None, **params: Any
) -> tuple[FACL, dict[str, Any]]:
    """Train ``name`` with agent seed ``seed`` on ``starts`` against the seeking evader."""
    agent = make_agent(name, cfg, seed=seed, **_budget(games), **params)
    assert isinstance(agent, FACL)
    n_games = agent.params.critic_games + agent.params.games
    report = train_online(
        agent, cfg, n_games, 1 + seed, {"evader_0": seek_target(cfg)}, starts=starts[:n_games]
    )
    return agent, report.as_dict()


def evaluate(
    cfg: GameConfig, policy: Any, starts: list[Any], optimal_times: list[float]
) -> dict[str, Any]:
    """Capture rate, time ratio on ``starts`` and the outcome from the paper's test start."""
    evader = seek_target(cfg)
    t = time.perf_counter()
    games_played = play(cfg, {"pursuer_0": policy, "evader_0": evader}, starts)
    ratios = time_ratios(games_played, optimal_times)
    test = trajectory(cfg, {"pursuer_0": policy, "evader_0": evader}, twocars.PAPER_TEST_START)
    end = test["final"]["pursuer_0"]
    point = [float(v) for v in end["point"]]
    return {
        **summarise(games_played, ["evader_0"]),
        "mean_time_ratio": float(np.mean(ratios)) if ratios else float("nan"),
        "games": len(starts),
        "wall_time_s": time.perf_counter() - t,
        "test_start": {
            "outcome": end["outcome"],
            "time": float(end["time"]),
            "point": point,
            "distance_to_paper_point": float(
                np.hypot(point[0] - PAPER_POINT[0], point[1] - PAPER_POINT[1])
            ),
        },
    }


def hits(test_start: dict[str, Any]) -> bool:
    """Captured from the test start within HIT_RADIUS of the paper's point."""
    return test_start["outcome"] == "captured" and (
        test_start["distance_to_paper_point"] <= HIT_RADIUS
    )


def table4_correlation(chi: np.ndarray) -> float:
    """Correlation of a learned table's change from Table 3 with Table 4's change."""
    a, b = (np.asarray(chi) - TABLE_3).ravel(), (TABLE_4 - TABLE_3).ravel()
    if np.std(a) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def table4_agent(cfg: GameConfig) -> FACL:
    """The faithful controller with the paper's own learned consequents (Table 4)."""
    agent = make_agent("facl", cfg)
    assert isinstance(agent, FACL)
    agent.chi = TABLE_4.reshape(-1).tolist()
    return agent


def spread(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
        "min": float(a.min()),
        "max": float(a.max()),
    }


def _eval_data(cfg: GameConfig, n_eval: int, eval_seed: int) -> tuple[list[Any], list[float]]:
    starts = evaluation_starts(cfg, n_eval, eval_seed, accept=capturable)
    return starts, [solve_start(cfg, s).time for s in starts]


def _sensitivity_cell(job: tuple[Any, ...]) -> dict[str, Any]:
    sigma, terminal, seed, starts, eval_starts, optimal_times, games = job
    cfg = twocars.make_config()
    agent, _ = train("facl", cfg, seed, starts, games, sigma=sigma, terminal=terminal)
    r = evaluate(cfg, agent, eval_starts, optimal_times)
    return {
        "sigma": sigma,
        "terminal": terminal,
        "seed": seed,
        "capture_rate": r["capture_rate"],
        "mean_time_ratio": r["mean_time_ratio"],
        "test_start": r["test_start"],
        "hit": hits(r["test_start"]),
        "table4_correlation": table4_correlation(agent.actor_table),
        "chi_ze_ze": float(agent.actor_table[2, 2]),
    }


def sensitivity(
    out: str | Path = "results/paper_sensitivity",
    seeds: tuple[int, ...] = DEFAULT_SEEDS,
    sigmas: tuple[float, ...] = SIGMAS,
    terminals: tuple[str, ...] = TERMINALS,
    n_eval: int = 500,
    eval_seed: int = 2010,
    games: int | None = None,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """The faithful learner over sigma x terminal handling x seeds: capture rate (mean +-
    std), test-start hits (within HIT_RADIUS px of the paper's point) and the correlation of
    the learned change from Table 3 with Table 4's. Writes sensitivity.md and .json."""
    from concurrent.futures import ProcessPoolExecutor

    out = Path(out)
    cfg = twocars.make_config()
    t0 = time.perf_counter()
    n_games = 1100 if games is None else games
    eval_starts, optimal_times = _eval_data(cfg, n_eval, eval_seed)
    jobs_starts = {s: train_seed_starts(cfg, s, n_games) for s in seeds}
    jobs = [
        (sigma, terminal, s, jobs_starts[s], eval_starts, optimal_times, games)
        for sigma in sigmas
        for terminal in terminals
        for s in seeds
    ]
    bar = dict(total=len(jobs), desc="sensitivity", disable=not progress)
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            cells = list(tqdm(pool.map(_sensitivity_cell, jobs), **bar))
    else:
        cells = [_sensitivity_cell(j) for j in tqdm(jobs, **bar)]
    rows = []
    for sigma in sigmas:
        for terminal in terminals:
            mine = [c for c in cells if c["sigma"] == sigma and c["terminal"] == terminal]
            rates = spread([c["capture_rate"] for c in mine])
            rows.append(
                {
                    "sigma": sigma,
                    "terminal": terminal,
                    "seeds": len(mine),
                    "capture_rate": rates,
                    "hits": sum(c["hit"] for c in mine),
                    "test_start_x": [round(c["test_start"]["point"][0], 1) for c in mine],
                    "table4_correlation": spread([c["table4_correlation"] for c in mine]),
                }
            )
    results = {
        "seeds": list(seeds),
        "games": n_games,
        "n_eval": n_eval,
        "rows": rows,
        "cells": cells,
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json_atomic(out / "sensitivity.json", results)
    write_bytes_atomic(out / "sensitivity.md", sensitivity_markdown(results).encode())
    return results


def sensitivity_markdown(results: dict[str, Any]) -> str:
    n = len(results["seeds"])
    lines = [
        f"| sigma | V(k+1) at game end | capture rate (mean +- std, {n} seeds) | "
        f"test start within {HIT_RADIUS:.0f} px of (129, 110) | corr. with Table 4's change |",
        "|---|---|---|---|---|",
    ]
    for r in results["rows"]:
        c, k = r["capture_rate"], r["table4_correlation"]
        terminal = "bootstrapped (as written)" if r["terminal"] == "bootstrap" else "zero"
        lines.append(
            f"| {r['sigma']:g} | {terminal} | {c['mean']:.3f} +- {c['std']:.3f} | "
            f"{r['hits']}/{r['seeds']} | {k['mean']:+.2f} |"
        )
    return "\n".join(lines) + "\n"


SUMMARY_COLUMNS = (
    "controller",
    "seed",
    "capture_rate",
    "escape_rate",
    "mean_capture_time",
    "mean_time_ratio",
    "test_outcome",
    "test_time",
    "test_x",
    "test_y",
    "distance_to_paper_point",
    "within_10px",
    "table4_correlation",
)


def summary_csv(results: dict[str, Any]) -> str:
    """One row per controller and seed (the fixed controllers: seed empty)."""
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)

    def row(label: str, seed: Any, ev: dict[str, Any], corr: Any = "") -> None:
        ts = ev["test_start"]
        writer.writerow(
            [
                label,
                seed,
                f"{ev['capture_rate']:.4f}",
                f"{ev['escape_rate']:.4f}",
                f"{ev['mean_capture_time']:.4f}",
                f"{ev['mean_time_ratio']:.5f}",
                ts["outcome"],
                f"{ts['time']:.2f}",
                f"{ts['point'][0]:.2f}",
                f"{ts['point'][1]:.2f}",
                f"{ts['distance_to_paper_point']:.2f}",
                int(hits(ts)),
                corr if corr == "" else f"{corr:.4f}",
            ]
        )

    for label, ev in results["evaluation"].items():
        if "(learned)" not in label:
            row(label, "", ev)
    for name in LEARNERS:
        for r in results["per_seed"][name]:
            corr = r["table4_correlation"] if name == "facl" else ""
            row(name, r["seed"], r["evaluation"], corr)
    return buffer.getvalue()


def per_seed_markdown(results: dict[str, Any]) -> list[str]:
    """The per-seed table and the spread over seeds."""
    lines = [
        "| learner | seed | capture rate | time ratio | test start | "
        "px from (129, 110) | corr. with Table 4's change |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in LEARNERS:
        for r in results["per_seed"][name]:
            ev, ts = r["evaluation"], r["evaluation"]["test_start"]
            corr = r["table4_correlation"]
            lines.append(
                f"| {name} | {r['seed']} | {ev['capture_rate']:.3f} | "
                f"{ev['mean_time_ratio']:.4f} | {ts['outcome']} at ({ts['point'][0]:.1f}, "
                f"{ts['point'][1]:.1f}), {ts['time']:.2f} s | "
                f"{ts['distance_to_paper_point']:.1f} | "
                + ("" if np.isnan(corr) else f"{corr:+.2f}")
                + " |"
            )
    lines += [
        "",
        "| learner | seeds | capture rate mean +- std (min-max) | time ratio mean | "
        "test start captured | within 10 px of (129, 110) |",
        "|---|---|---|---|---|---|",
    ]
    for name in LEARNERS:
        sp = results["spread"][name]
        c = sp["capture_rate"]
        lines.append(
            f"| {name} | {sp['seeds']} | {c['mean']:.3f} +- {c['std']:.3f} "
            f"({c['min']:.3f}-{c['max']:.3f}) | {sp['mean_time_ratio']['mean']:.4f} | "
            f"{sp['test_start_captured']}/{sp['seeds']} | {sp['hits']}/{sp['seeds']} |"
        )
    return lines


def parse_seeds(text: str) -> tuple[int, ...]:
    """'1-10' or '1,2,3' (or a mix: '1-3,7')."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.strip().partition("-")
        try:
            seeds += range(int(lo), int(hi) + 1) if hi else [int(lo)]
        except ValueError:
            raise ValueError(f"seeds must be integers or ranges like 1-10, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"seeds must be distinct integers >= 0, got {text!r}")
    return tuple(seeds)
