"""The population-trained pursuers' exploitability round by round, as a figure: one panel per
game (``benchmarks.population``'s ``summary.json`` of each folder given), the pursuer's
capture rate against its best response after each round (mean over the seeds, 95% BCa
interval), beside the reference law's against its own best response on the same starts::

    python -m benchmarks.population_figure results/population/paper_ppo \\
        results/population/turn_rate_0.3_ppo --out docs/population_rounds.png

Folders of the same game (the same ``config``) share a panel: e.g. PPO and its residual
correction to pn trained in the paper's game.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twocars.config import make_config

LABELS = {"ppo": "PPO pursuer", "ppo_residual": "PPO's correction to pn"}


def game_title(config: dict[str, Any]) -> str:
    """A panel's title: the paper's game, or what the variant changes (with the pursuer's
    turning circle when its turn rate changes)."""
    if not config:
        return "the paper's game"
    changed = ", ".join(f"{k} = {v}" for k, v in sorted(config.items()))
    game = make_config(**config)
    if "pursuer_turn_rate" in config or "pursuer_speed" in config:
        across = 2 * game.pursuer_speed / game.pursuer_turn_rate
        x0, y0, x1, y1 = game.arena
        changed += (
            f"\n(pursuer's turning circle {across:.0f} px across, arena {y1 - y0:.0f} px high)"
        )
    return changed


def load(folders: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Each folder's ``summary.json``; a folder without one is named in the error."""
    out = []
    for folder in folders:
        path = Path(folder) / "summary.json"
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: no population summary (benchmarks.exploit --population)"
            )
        out.append(json.loads(path.read_text()))
    return out


def _reach(rate: dict[str, Any], end: str) -> float:
    """How far an interval's ``end`` lies from its mean (0 where it has none: one seed, or
    every seed alike)."""
    value = rate[end]
    return 0.0 if value is None else abs(value - rate["mean"])


def plot(summaries: Sequence[dict[str, Any]], path: str | Path) -> str:
    """The figure (PNG, written atomically); returns the file's name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.figures import save_figure

    games: dict[str, list[dict[str, Any]]] = {}
    for s in summaries:
        games.setdefault(json.dumps(s.get("config", {}), sort_keys=True), []).append(s)
    width = max(7.0, 5.5 * len(games))
    fig, axes = plt.subplots(1, len(games), figsize=(width, 4.6), squeeze=False, sharey=True)
    for ax, (key, group) in zip(axes[0], games.items(), strict=True):
        ref = group[0]["reference_rates"]["best_response"]
        rounds = max(len(s["rounds"]) for s in group)
        lo, hi = ref["ci_low"], ref["ci_high"]
        ax.axhline(ref["mean"], color="black", lw=1.5,
                   label=f"{group[0]['reference']} vs its best response (band: 95% BCa)")  # fmt: skip
        if lo is not None and hi is not None:
            ax.axhspan(lo, hi, color="black", alpha=0.12)
        for k, s in enumerate(group):
            xs = [r["round"] + 0.08 * k for r in s["rounds"]]
            rates = [r["best_response"] for r in s["rounds"]]
            ys = [r["mean"] for r in rates]
            err = [[_reach(r, "ci_low") for r in rates], [_reach(r, "ci_high") for r in rates]]
            label = f"{LABELS.get(s.get('pursuer', 'ppo'), s.get('pursuer'))} vs its best response"
            ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=label)
        ax.set_title(game_title(json.loads(key)), fontsize=10)
        ax.set_xticks(range(rounds))
        ax.set_xlabel("round (0: trained against the scripted evader only)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0][0].set_ylabel("capture rate against its best response")
    seeds = "/".join(str(n) for n in sorted({len(s["seeds"]) for s in summaries}))
    fig.suptitle(
        "Pursuers trained against a growing pool of best responses, round by round\n"
        f"(held-out capturable starts; mean of {seeds} seeds, 95% BCa intervals)",
        fontsize=10,
    )
    fig.tight_layout()
    name = save_figure(fig, Path(path))
    plt.close(fig)
    return name


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.population_figure", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("folders", nargs="+", help="benchmarks.exploit --population outputs")
    parser.add_argument("--out", required=True, help="the PNG to write")
    args = parser.parse_args(argv)
    try:
        runs = load(args.folders)
    except (OSError, ValueError) as err:
        parser.error(str(err))
    return plot(runs, args.out)


if __name__ == "__main__":
    main()
