"""The report's comparison of the two tracks (``agents.tracks``): per agent, each track's
figures side by side, and the converged track's budgets; and how a figure over seeds is
written in a table."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np


def cell(agg: dict[str, float], fmt: str) -> str:
    if not np.isfinite(agg["mean"]):
        return "-"
    text = fmt.format(agg["mean"])
    if agg["n"] > 1 and agg["ci_high"] > agg["ci_low"]:
        text += f" [{fmt.format(agg['ci_low'])}, {fmt.format(agg['ci_high'])}]"
    return text


TRACK_COLUMNS = (
    ("capture_rate", "capture", "{:.3f}"),
    ("mean_time_ratio", "time / optimal", "{:.4f}"),
    ("env_steps", "env-steps", "{:.3g}"),
    ("train_wall_time_s", "train time (s)", "{:.1f}"),
)


def tracks_table(rows: list[dict[str, Any]], scenario: str) -> str:
    """The two tracks side by side in ``scenario``: per agent, each track's capture rate,
    time ratio, env-steps and training time (means over seeds); a fixed law's one record
    (track "both") fills its row once. '' when the scenario has no converged runs."""
    mine = [r for r in rows if r["scenario"] == scenario]
    if not any(r["track"] == "converged" for r in mine):
        return ""
    by_agent: dict[str, dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in mine:
        by_agent[r["agent"]][r["track"]] = r
    header = ["agent"] + [
        f"{t}: {label}" for t in ("paper", "converged") for _, label, _ in TRACK_COLUMNS
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for agent, tracks in sorted(by_agent.items()):
        cells = [agent]
        for track in ("paper", "converged"):
            row = tracks.get(track) or tracks.get("both")
            for metric, _, fmt in TRACK_COLUMNS:
                cells.append("-" if row is None else cell({**row[metric], "n": 1}, fmt))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def converged_budgets(meta: dict[str, Any]) -> list[str]:
    """The converged track's budgets (per agent: the env-steps of its runs)."""
    budgets = meta.get("converged_budgets") or {}
    if not budgets:
        return []
    per_agent: dict[str, set[int]] = defaultdict(set)
    for run_id, steps in budgets.items():
        per_agent[run_id.split("__")[0]].add(int(steps))
    text = ", ".join(
        f"{agent} {'/'.join(f'{s:,}' for s in sorted(steps))}"
        for agent, steps in sorted(per_agent.items())
    )
    return [
        "- converged-track budget (env-steps per learning run, from the sampler's starts; "
        "learning curve: at each agent's declared points, on the first "
        f"{meta['curve_games']} evaluation starts): {text}"
    ]
