"""The reproduction of Givigi, Schwartz & Lu (2010): ``python -m benchmarks.run --suite paper``.

Trains the paper's fuzzy actor-critic (``facl``: Algorithm 1 as written) and the documented
improved variant (``facl_improved``) for 100 critic-only games and 1000 games from random
capturable starts, then evaluates them, Table 3, pure pursuit, proportional navigation and
the time-optimal solver on seeded capturable starts never used in training, and writes a
report (markdown, JSON and PNG figures: Figs 19-22 of the paper and more).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import twocars
from agents.facl import FACL, TABLE_3, TABLE_4
from agents.fuzzy import LABELS
from agents.registry import make_agent
from agents.training import train_online
from baselines.optimal import capturable, solve_start
from benchmarks.evaluate import (
    evaluation_starts,
    play,
    summarise,
    time_ratios,
    trajectory,
)
from benchmarks.report import save_figure
from twocars.config import GameConfig
from twocars.io import write_bytes_atomic, write_json_atomic
from twocars.policies import seek_target


def run(
    out: str | Path = "results/paper",
    n_eval: int = 500,
    train_seed: int = 1,
    eval_seed: int = 2010,
    agent_seed: int = 0,
    games: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train, evaluate, write the report; returns the figures as a dict. ``games`` (if given)
    shortens training to that many games (critic-only games scaled alike)."""
    out = Path(out)
    cfg = twocars.make_config()
    evader = seek_target(cfg)
    results: dict[str, Any] = {"config": cfg.to_dict(), "training": {}, "evaluation": {}}
    learners: dict[str, FACL] = {}
    initial: dict[str, FACL] = {}
    for name in ("facl", "facl_improved"):
        kwargs: dict[str, Any] = {}
        if games is not None:
            kwargs = {"critic_games": max(1, games // 11), "games": games - max(1, games // 11)}
        agent = make_agent(name, cfg, seed=agent_seed, **kwargs)
        assert isinstance(agent, FACL)
        initial[name] = make_agent(name, cfg, **kwargs)  # type: ignore[assignment]
        n_games = agent.params.critic_games + agent.params.games
        report = train_online(
            agent,
            cfg,
            n_games,
            train_seed,
            {"evader_0": evader},
            start_filter=capturable,
            progress=progress,
        )
        results["training"][name] = report.as_dict()
        learners[name] = agent
        agent.save(out / f"{name}.npz")
    t0 = time.perf_counter()
    starts = evaluation_starts(cfg, n_eval, eval_seed, accept=capturable)
    optimal_times = [solve_start(cfg, s).time for s in starts]
    results["evaluation_starts_time_s"] = time.perf_counter() - t0
    policies: dict[str, Any] = {
        "Table 3 (untrained facl)": initial["facl"],
        "facl (learned)": learners["facl"],
        "facl_improved (untrained)": initial["facl_improved"],
        "facl_improved (learned)": learners["facl_improved"],
        "pure_pursuit": make_agent("pure_pursuit", cfg),
        "pn": make_agent("pn", cfg),
        "optimal": make_agent("optimal", cfg),
    }
    for label, policy in tqdm(
        policies.items(), desc="evaluating", disable=not progress, leave=False
    ):
        t = time.perf_counter()
        games_played = play(cfg, {"pursuer_0": policy, "evader_0": evader}, starts)
        ratios = time_ratios(games_played, optimal_times)
        test = trajectory(cfg, {"pursuer_0": policy, "evader_0": evader}, twocars.PAPER_TEST_START)
        end = test["final"]["pursuer_0"]
        results["evaluation"][label] = {
            **summarise(games_played, ["evader_0"]),
            "mean_time_ratio": float(np.mean(ratios)) if ratios else float("nan"),
            "games": len(starts),
            "wall_time_s": time.perf_counter() - t,
            "test_start": {
                "outcome": end["outcome"],
                "time": end["time"],
                "point": list(end["point"]),
            },
        }
    plan = solve_start(cfg, twocars.PAPER_TEST_START)
    results["test_start_optimal"] = {"time": plan.time, "point": list(plan.point)}
    for label in ("facl (learned)", "facl_improved (learned)"):
        point = results["evaluation"][label]["test_start"]["point"]
        results["evaluation"][label]["test_start"]["distance_to_optimal_point"] = float(
            np.hypot(point[0] - plan.point[0], point[1] - plan.point[1])
        )
    results["tables"] = {
        "table_3": TABLE_3.tolist(),
        "table_4": TABLE_4.tolist(),
        "facl_learned": learners["facl"].actor_table.tolist(),
        "facl_improved_learned": learners["facl_improved"].actor_table.tolist(),
    }
    figures = draw_figures(out, cfg, initial, learners, plan)
    results["figures"] = figures
    write_json_atomic(out / "results.json", results)
    write_bytes_atomic(out / "report.md", report_markdown(results).encode())
    return results


def draw_figures(
    out: Path, cfg: GameConfig, initial: dict[str, FACL], learned: dict[str, FACL], plan: Any
) -> list[str]:
    """Figs 19-20 (control surfaces) and 21-22 (trajectories from the test start)."""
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
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=True)
    for ax, name in zip(axes, ("facl", "facl_improved"), strict=True):
        for label, agent, style in (("before", initial[name], "--"), ("after", learned[name], "-")):
            t = trajectory(cfg, {"pursuer_0": agent, "evader_0": evader}, twocars.PAPER_TEST_START)
            p = t["paths"]["pursuer_0"]
            ax.plot(
                p[:, 0],
                p[:, 1],
                style,
                color="tab:red",
                label=f"pursuer {label} ({t['final']['pursuer_0']['outcome']})",
            )
            if label == "after":
                e = t["paths"]["evader_0"]
                ax.plot(e[:, 0], e[:, 1], color="tab:blue", label="evader")
        ax.plot(*plan.point, "k*", markersize=12, label=f"optimal interception ({plan.time:.2f} s)")
        ax.plot(*cfg.target, "go", markersize=10, label="target")
        x0, y0, x1, y1 = cfg.arena
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.3")
        ax.set_aspect("equal")
        ax.set_title(f"{name} from the paper's test start")
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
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
