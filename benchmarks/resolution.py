"""How a Q-table's resolution trades learning speed against capture quality (the paper's
argument for fuzzy control over tables), beside the fuzzy actor-critic on the same inputs.

    python -m benchmarks.resolution [--bins 3,5,7,11,15] [--budgets 275,1100,2200] [--out DIR]

Every learner trains on the same seeded capturable starts of the paper's game and is
evaluated on the benchmark's evaluation starts; writes resolution.md, .json and .png.
"""

from __future__ import annotations

import argparse
import io
import time
from pathlib import Path
from typing import Any

from agents.facl import FACL
from agents.training import train_online
from baselines.qlearning import QLearning
from benchmarks.evaluate import play_games, summarise
from benchmarks.runner import EVAL_SEED, start_set
from twocars.config import make_config
from twocars.io import write_bytes_atomic, write_json_atomic
from twocars.policies import seek_target


def sweep(
    bins: list[int], budgets: list[int], out: Path, n_eval: int = 200, seed: int = 0
) -> list[dict[str, Any]]:
    cfg = make_config()
    evader = seek_target(cfg)
    cache = str(out / "starts")
    train = start_set("paper_1v1", "train", 1000 + seed, max(budgets), cache)
    evaluation = start_set("paper_1v1", "eval", EVAL_SEED, n_eval, cache)
    rows = []
    learners: list[tuple[str, Any]] = [
        (f"qlearning, {b} x {b} cells", lambda b=b: QLearning(cfg, bins=b)) for b in bins
    ]
    learners.append(("facl (5 x 5 sets)", lambda: FACL(cfg)))
    for label, make in learners:
        for budget in budgets:
            agent = make()
            agent.seed(seed)
            agent.set_budget(budget)
            t0 = time.perf_counter()
            report = train_online(
                agent, cfg, budget, seed, {"evader_0": evader}, starts=train[:budget]
            )
            result = summarise(
                play_games(cfg, {"pursuer_0": agent, "evader_0": evader}, evaluation), ["evader_0"]
            )
            cells = agent.table.size if isinstance(agent, QLearning) else agent.actor_table.size
            rows.append(
                {
                    "learner": label,
                    "parameters": int(cells),
                    "games": budget,
                    "capture_rate": result["capture_rate"],
                    "mean_capture_time": result["mean_capture_time"],
                    "train_wall_time_s": report.wall_time_s,
                    "env_steps": report.env_steps,
                    "total_time_s": time.perf_counter() - t0,
                }
            )
    return rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.resolution",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--bins", default="3,5,7,11,15")
    parser.add_argument("--budgets", default="275,1100,2200")
    parser.add_argument("--out", default="results/resolution")
    args = parser.parse_args(argv)
    try:
        bins = [int(b) for b in args.bins.split(",")]
        budgets = [int(b) for b in args.budgets.split(",")]
    except ValueError:
        parser.error("--bins and --budgets take comma-separated integers")
    if min(bins) < 1 or min(budgets) < 1:
        parser.error("--bins and --budgets must be >= 1")
    out = Path(args.out)
    rows = sweep(bins, budgets, out)
    lines = [
        "| learner | parameters | games | capture rate | capture time (s) | train time (s) |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['learner']} | {r['parameters']} | {r['games']} | {r['capture_rate']:.3f} | "
        f"{r['mean_capture_time']:.2f} | {r['train_wall_time_s']:.2f} |"
        for r in rows
    ]
    table = "\n".join(lines) + "\n"
    write_json_atomic(out / "resolution.json", rows)
    write_bytes_atomic(
        out / "resolution.md",
        ("# Table resolution\n\n" + table + "\n![](resolution.png)\n").encode(),
    )
    _plot(out / "resolution.png", rows)
    print(table)
    return rows


def _plot(path: Path, rows: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6, 4))
    for learner in dict.fromkeys(r["learner"] for r in rows):
        sel = [r for r in rows if r["learner"] == learner]
        ax.plot([r["games"] for r in sel], [r["capture_rate"] for r in sel], "o-", label=learner)
    ax.set_xlabel("training games")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("capture rate (paper_1v1 evaluation starts)")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    write_bytes_atomic(path, buffer.getvalue())
    plt.close(fig)


if __name__ == "__main__":
    main()
