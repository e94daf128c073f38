"""The reproduction of Givigi, Schwartz & Lu (2010): ``python -m benchmarks.run --suite paper``.

Trains the paper's fuzzy actor-critic (``facl``: Algorithm 1 as written) and the documented
improved variant (``facl_improved``) on each of seeds 1-10 for 100 critic-only games and
1000 games from random capturable starts, then evaluates them, Table 3, Table 4, pure
pursuit, proportional navigation and the time-optimal solver on seeded capturable starts
never used in training, and writes a report (markdown, JSON, summary.csv, each seed's agents
and PNG figures: Figs 19-22 of the paper with every seed's test-start capture point).
``python -m benchmarks.paper --sensitivity`` writes the sigma x terminal handling table
(``benchmarks.paper_seeds.sensitivity``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import twocars
from agents.base import Agent
from agents.facl import FACL, TABLE_3, TABLE_4
from agents.fuzzy import LABELS
from agents.registry import make_agent
from agents.training import draw_starts
from baselines.optimal import capturable, solve_start
from benchmarks.evaluate import (
    trajectory,
)
from benchmarks.paper_seeds import (  # noqa: F401 - re-exported: the suite's API
    DEFAULT_SEEDS,
    HIT_RADIUS,
    LEARNERS,
    PAPER_POINT,
    SIGMAS,
    SUMMARY_COLUMNS,
    TERMINALS,
    _budget,
    _eval_data,
    evaluate,
    hits,
    parse_seeds,
    per_seed_markdown,
    sensitivity,
    sensitivity_markdown,
    spread,
    summary_csv,
    table4_agent,
    table4_correlation,
    train,
)
from benchmarks.report import save_figure
from twocars.config import GameConfig
from twocars.io import write_bytes_atomic, write_json_atomic
from twocars.policies import seek_target


def _train_seed(job: tuple[Any, ...]) -> dict[str, Any]:
    """Train both learners on one seed, save them, evaluate them (a worker's job)."""
    out, seed, starts_seed, games, eval_starts, optimal_times = job
    cfg = twocars.make_config()
    n_games = 1100 if games is None else games
    t0 = time.perf_counter()
    starts = draw_starts(cfg, n_games, starts_seed, capturable)
    starts_time = time.perf_counter() - t0
    rows: dict[str, Any] = {}
    for name in LEARNERS:
        agent, report = train(name, cfg, seed, starts, games)
        report["starts_time_s"] = starts_time  # drawn once per seed, for both learners
        agent.save(Path(out) / f"{name}_seed{seed}.npz")
        rows[name] = {
            "seed": seed,
            "training": report,
            "evaluation": evaluate(cfg, agent, eval_starts, optimal_times),
            "table": agent.actor_table.tolist(),
            "table4_correlation": table4_correlation(agent.actor_table)
            if name == "facl"
            else float("nan"),
        }
    return rows


def run(
    out: str | Path = "results/paper",
    n_eval: int = 500,
    seeds: tuple[int, ...] | None = None,
    eval_seed: int = 2010,
    games: int | None = None,
    progress: bool = True,
    train_seed: int | None = None,
    agent_seed: int | None = None,
    workers: int = 2,
) -> dict[str, Any]:
    """Train both learners on each of ``seeds`` (default DEFAULT_SEEDS; seed s: agent seed
    s, training starts seed 1 + s), evaluate, write the report; returns the figures as a
    dict. ``agent_seed`` (and ``train_seed``, its starts' seed) is the one-seed form.
    ``games`` (if given) shortens training to that many games (critic-only games scaled
    alike). Saves ``<learner>_seed<s>.npz`` per seed and ``summary.csv`` (one row per
    controller and seed)."""
    from concurrent.futures import ProcessPoolExecutor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if seeds is None:
        seeds = DEFAULT_SEEDS if agent_seed is None else (agent_seed,)
    seeds = tuple(seeds)
    starts_seeds = [1 + s for s in seeds]
    if train_seed is not None:
        if len(seeds) != 1:
            raise ValueError("train_seed goes with one seed")
        starts_seeds = [train_seed]
    cfg = twocars.make_config()
    t_all = time.perf_counter()
    results: dict[str, Any] = {"config": cfg.to_dict(), "seeds": list(seeds), "training": {}}
    t0 = time.perf_counter()
    starts, optimal_times = _eval_data(cfg, n_eval, eval_seed)
    results["evaluation_starts_time_s"] = time.perf_counter() - t0
    jobs = [
        (str(out), s, ss, games, starts, optimal_times)
        for s, ss in zip(seeds, starts_seeds, strict=True)
    ]
    bar = dict(total=len(jobs), desc="training seeds", disable=not progress)
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(min(workers, len(jobs))) as pool:
            done = list(tqdm(pool.map(_train_seed, jobs), **bar))
    else:
        done = [_train_seed(j) for j in tqdm(jobs, **bar)]
    per_seed = {name: [d[name] for d in done] for name in LEARNERS}
    results["per_seed"] = per_seed
    first = seeds[0]
    for name in LEARNERS:
        results["training"][name] = per_seed[name][0]["training"]
    learners: dict[str, FACL] = {}
    initial: dict[str, FACL] = {}
    for name in LEARNERS:
        loaded = Agent.load(out / f"{name}_seed{first}.npz")
        assert isinstance(loaded, FACL)
        learners[name] = loaded
        initial[name] = make_agent(name, cfg, **_budget(games))  # type: ignore[assignment]
    results["spread"] = {}
    for name in LEARNERS:
        rows = [r["evaluation"] for r in per_seed[name]]
        results["spread"][name] = {
            "capture_rate": spread([r["capture_rate"] for r in rows]),
            "mean_time_ratio": spread([r["mean_time_ratio"] for r in rows]),
            "test_start_captured": sum(r["test_start"]["outcome"] == "captured" for r in rows),
            "hits": sum(hits(r["test_start"]) for r in rows),
            "seeds": len(rows),
        }
    results["spread"]["facl"]["table4_correlation"] = spread(
        [r["table4_correlation"] for r in per_seed["facl"]]
    )
    policies: dict[str, Any] = {
        "Table 3 (untrained facl)": initial["facl"],
        "Table 4 (the paper's learned table)": table4_agent(cfg),
        "facl_improved (untrained)": initial["facl_improved"],
        "pure_pursuit": make_agent("pure_pursuit", cfg),
        "pn": make_agent("pn", cfg),
        "optimal": make_agent("optimal", cfg),
    }
    results["evaluation"] = {}
    for label, policy in tqdm(
        policies.items(), desc="evaluating", disable=not progress, leave=False
    ):
        results["evaluation"][label] = evaluate(cfg, policy, starts, optimal_times)
    results["evaluation"]["facl (learned)"] = per_seed["facl"][0]["evaluation"]
    results["evaluation"]["facl_improved (learned)"] = per_seed["facl_improved"][0]["evaluation"]
    plan = solve_start(cfg, twocars.PAPER_TEST_START)
    results["test_start_optimal"] = {"time": plan.time, "point": list(plan.point)}
    for name in LEARNERS:
        for r in per_seed[name]:
            point = r["evaluation"]["test_start"]["point"]
            r["evaluation"]["test_start"]["distance_to_optimal_point"] = float(
                np.hypot(point[0] - plan.point[0], point[1] - plan.point[1])
            )
    results["tables"] = {
        "table_3": TABLE_3.tolist(),
        "table_4": TABLE_4.tolist(),
        "facl_learned": learners["facl"].actor_table.tolist(),
        "facl_improved_learned": learners["facl_improved"].actor_table.tolist(),
    }
    points = {name: [r["evaluation"]["test_start"] for r in per_seed[name]] for name in LEARNERS}
    table4_point = results["evaluation"]["Table 4 (the paper's learned table)"]["test_start"]
    figures = draw_figures(out, cfg, initial, learners, plan, points, table4_point, first)
    results["figures"] = figures
    results["wall_time_s"] = time.perf_counter() - t_all
    write_json_atomic(out / "results.json", results)
    write_bytes_atomic(out / "summary.csv", summary_csv(results).encode())
    write_bytes_atomic(out / "report.md", report_markdown(results).encode())
    return results


def draw_figures(
    out: Path,
    cfg: GameConfig,
    initial: dict[str, FACL],
    learned: dict[str, FACL],
    plan: Any,
    points: dict[str, list[dict[str, Any]]] | None = None,
    table4_point: dict[str, Any] | None = None,
    first: int = 0,
) -> list[str]:
    """Figs 19-20 (control surfaces) and 21-22 (trajectories from the test start of seed
    ``first``), with every seed's test-start capture point (``points``), the paper's
    (129, 110) and Table 4's own capture point marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for name in ("facl", "facl_improved"):
        fig = plt.figure(figsize=(10, 4.2))
        for k, (title, agent) in enumerate(
            (("before learning", initial[name]), ("after learning", learned[name]))
        ):
            ax = fig.add_subplot(1, 2, k + 1, projection="3d")
            g0, g1, surface = agent.actor_system().surface(n=41)
            xx, yy = np.meshgrid(g0, g1, indexing="ij")
            ax.plot_surface(xx, yy, np.clip(surface, -1, 1), cmap="coolwarm", linewidth=0)
            ax.set_xlabel(agent.params.inputs[0])
            ax.set_ylabel(agent.params.inputs[1])
            ax.set_zlabel("delta")
            ax.set_title(f"{name}: {title}")
        fig.tight_layout()
        names.append(save_figure(fig, out / f"surface_{name}.png", dpi=110))
        plt.close(fig)
    assert cfg.target is not None  # the paper's game has one
    evader = seek_target(cfg)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.4), sharey=True)
    for ax, name in zip(axes, ("facl", "facl_improved"), strict=True):
        for label, agent, style in (
            ("before", initial[name], "--"),
            (f"after, seed {first}", learned[name], "-"),
        ):
            t = trajectory(cfg, {"pursuer_0": agent, "evader_0": evader}, twocars.PAPER_TEST_START)
            p = t["paths"]["pursuer_0"]
            ax.plot(
                p[:, 0],
                p[:, 1],
                style,
                color="tab:red",
                label=f"pursuer {label} ({t['final']['pursuer_0']['outcome']})",
            )
            if label.startswith("after"):
                e = t["paths"]["evader_0"]
                ax.plot(e[:, 0], e[:, 1], color="tab:blue", label="evader")
        if points is not None:
            caught = [p["point"] for p in points[name] if p["outcome"] == "captured"]
            if caught:
                xy = np.asarray(caught)
                n_hit = sum(hits(p) for p in points[name])
                ax.scatter(
                    xy[:, 0],
                    xy[:, 1],
                    s=22,
                    facecolors="none",
                    edgecolors="tab:purple",
                    label=f"capture point, each of {len(points[name])} seeds "
                    f"({n_hit} within {HIT_RADIUS:.0f} px of the paper's)",
                    zorder=5,
                )
        ax.plot(*PAPER_POINT, "kx", markersize=10, mew=2, label="paper's capture point (129, 110)")
        if table4_point is not None and table4_point["outcome"] == "captured":
            tx, ty = table4_point["point"]
            ax.plot(
                tx, ty, "D", color="tab:orange", label=f"Table 4 played here ({tx:.0f}, {ty:.0f})"
            )
        ax.plot(*plan.point, "k*", markersize=12, label=f"optimal interception ({plan.time:.2f} s)")
        ax.plot(*cfg.target, "go", markersize=10, label="target")
        x0, y0, x1, y1 = cfg.arena
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.3")
        ax.set_aspect("equal")
        ax.set_xlabel("x (px)")
        ax.set_ylabel("y (px)")
        ax.set_title(f"{name} from the paper's test start")
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(
        "Capture from the paper's test start: evader (50, 110), pursuer (15, 30) at 72 deg"
    )
    fig.tight_layout(rect=(0.0, 0.05, 1.0, 0.95))
    names.append(save_figure(fig, out / "trajectories.png", dpi=110))
    plt.close(fig)
    return names


def _table(rows: list[list[float]]) -> list[str]:
    labels = LABELS
    lines = ["| | NB | NS | ZE | PS | PB |", "|---|---|---|---|---|---|"]
    lines += [
        f"| {labels[i]} | " + " | ".join(f"{v:.4f}" for v in row) + " |"
        for i, row in enumerate(rows)
    ]
    return lines


def report_markdown(results: dict[str, Any]) -> str:
    ev = results["evaluation"]
    n = next(iter(ev.values()))["games"]
    lines = [
        "# Reproduction of Givigi, Schwartz & Lu (2010)",
        "",
        f"Evaluation on {n} seeded capturable starts never used in training; time ratio = "
        "capture time / optimal capture time over the captured games.",
        "",
        "| controller | capture rate | time ratio | mean capture time (s) | test start |",
        "|---|---|---|---|---|",
    ]
    for label, r in ev.items():
        ts = r["test_start"]
        where = (
            f"{ts['outcome']} at ({ts['point'][0]:.1f}, {ts['point'][1]:.1f}), {ts['time']:.2f} s"
        )
        lines.append(
            f"| {label} | {r['capture_rate']:.3f} | {r['mean_time_ratio']:.4f} | "
            f"{r['mean_capture_time']:.2f} | {where} |"
        )
    opt = results["test_start_optimal"]
    lines += [
        "",
        "facl (learned) and facl_improved (learned) above are seed "
        f"{results['seeds'][0]}; every seed:",
        "",
        *per_seed_markdown(results),
    ]
    lines += [
        "",
        f"Optimal interception from the test start: ({opt['point'][0]:.1f}, {opt['point'][1]:.1f}) "
        f"after {opt['time']:.2f} s.",
        "",
        "## Training",
        "",
        "| agent | games | env-steps | training wall time (s) | drawing capturable starts (s) |",
        "|---|---|---|---|---|",
    ]
    for name, t in results["training"].items():
        lines.append(
            f"| {name} | {t['games']} | {t['env_steps']} | {t['wall_time_s']:.2f} | {t['starts_time_s']:.2f} |"
        )
    tables = results["tables"]
    lines += ["", "## Consequents", "", "Table 3 (initial):", "", *_table(tables["table_3"])]
    lines += ["", "facl after learning:", "", *_table(tables["facl_learned"])]
    lines += ["", "The paper's Table 4 (after learning):", "", *_table(tables["table_4"])]
    lines += [
        "",
        "facl_improved after learning (inputs eps, los_rate):",
        "",
        *_table(tables["facl_improved_learned"]),
    ]
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in results["figures"]]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.paper", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--sensitivity", action="store_true", help="the sigma x terminal table")
    parser.add_argument("--out", default=None)
    parser.add_argument("--seeds", default="1-10", help="e.g. 1-10 or 1,2,3")
    parser.add_argument("--games", type=int, default=None)
    parser.add_argument("--n-eval", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    if args.games is not None and args.games < 0:
        parser.error("--games must be >= 0")
    if args.n_eval < 1 or args.workers < 1:
        parser.error("--n-eval and --workers must be >= 1")
    if args.sensitivity:
        r = sensitivity(
            args.out or "results/paper_sensitivity",
            seeds,
            n_eval=args.n_eval,
            games=args.games,
            workers=args.workers,
        )
        print(sensitivity_markdown(r))
    else:
        run(args.out or "results/paper", n_eval=args.n_eval, seeds=seeds, games=args.games)


if __name__ == "__main__":
    main()
