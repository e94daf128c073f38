"""The sweep's report: a table over seeds (mean and 95% bootstrap interval), CSV, PNG plots."""

from __future__ import annotations

import csv
import io
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.scenarios import get_scenario
from benchmarks.stats import aggregate
from twocars.io import write_bytes_atomic

COLUMNS = (
    ("capture_rate", "capture rate", "{:.3f}"),
    ("escape_rate", "escape rate", "{:.3f}"),
    ("mean_capture_time", "capture time (s)", "{:.2f}"),
    ("mean_time_ratio", "time / optimal", "{:.4f}"),
    ("train_wall_time_s", "train time (s)", "{:.1f}"),
    ("env_steps", "env-steps", "{:.0f}"),
)


def figure(value: Any) -> float:
    """A record's figure as a float: ``null`` (or anything not a number) is missing, NaN."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return float("nan")
    return float(value)


def summarise_runs(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (scenario, agent): every metric aggregated over the finished seeds."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    failed: dict[tuple[str, str], int] = defaultdict(int)
    for r in records:
        key = (r["spec"]["scenario"], r["spec"]["agent"])
        if r["status"] == "ok":
            groups[key].append(r)
        else:
            failed[key] += 1
    rows = []
    for key in sorted(set(groups) | set(failed)):
        runs = groups.get(key, [])
        row: dict[str, Any] = {
            "scenario": key[0],
            "agent": key[1],
            "seeds": len(runs),
            "failed": failed[key],
        }
        for metric, _, _ in COLUMNS:
            row[metric] = aggregate([figure(r["metrics"].get(metric)) for r in runs])
        rows.append(row)
    return rows


def _cell(agg: dict[str, float], fmt: str) -> str:
    if not np.isfinite(agg["mean"]):
        return "-"
    text = fmt.format(agg["mean"])
    if agg["n"] > 1 and agg["ci_high"] > agg["ci_low"]:
        text += f" [{fmt.format(agg['ci_low'])}, {fmt.format(agg['ci_high'])}]"
    return text


def markdown_table(rows: list[dict[str, Any]]) -> str:
    header = ["scenario", "agent", "seeds", *[label for _, label, _ in COLUMNS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        seeds = f"{row['seeds']}" + (f" ({row['failed']} failed)" if row["failed"] else "")
        cells = [row["scenario"], row["agent"], seeds]
        cells += [_cell(row[m], fmt) for m, _, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def robustness_table(records: list[dict[str, Any]]) -> str:
    """Capture rate per agent without and under each disturbance (mean over seeds)."""
    runs = [r for r in records if r["status"] == "ok" and r.get("robustness")]
    if not runs:
        return ""
    labels = list(runs[0]["robustness"])
    by_agent: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        by_agent[r["spec"]["agent"]].append(r)
    lines = ["| agent | none | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 2)]
    for agent, rs in sorted(by_agent.items()):
        rates = [[figure(x["metrics"].get("capture_rate")) for x in rs]]
        rates += [
            [figure(x["robustness"].get(d, {}).get("capture_rate")) for x in rs] for d in labels
        ]
        cells = [_cell({**aggregate(r), "n": 1}, "{:.3f}") for r in rates]  # means only
        lines.append(f"| {agent} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_text(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    header = ["scenario", "agent", "seeds", "failed"]
    for m, _, _ in COLUMNS:
        header += [m, f"{m}_ci_low", f"{m}_ci_high"]
    writer.writerow(header)
    for row in rows:
        line = [row["scenario"], row["agent"], row["seeds"], row["failed"]]
        for m, _, _ in COLUMNS:
            line += [row[m]["mean"], row[m]["ci_low"], row[m]["ci_high"]]
        writer.writerow(line)
    return buffer.getvalue()


def write_report(out: Path, records: list[dict[str, Any]], title: str) -> str:
    """Write report.md, summary.csv and the plots; returns the markdown table."""
    rows = summarise_runs(records)
    table = markdown_table(rows)
    figures = plot(out, records, rows)
    failures = [r for r in records if r["status"] != "ok"]
    robust = {
        scenario: robustness_table([r for r in records if r["spec"]["scenario"] == scenario])
        for scenario in sorted({r["spec"]["scenario"] for r in records if r.get("robustness")})
    }
    text = [
        f"# {title}",
        "",
        "Mean over seeds, with the 95% bootstrap interval in brackets.",
        "",
        table,
    ]
    for scenario, table_text in robust.items():
        if table_text:
            text += [
                f"## Robustness: {scenario} agents, trained without disturbances (capture rate)",
                "",
                table_text,
            ]
    if failures:
        text += (
            ["## Failed runs", ""]
            + [f"- `{r['run_id']}`: {r.get('error')}" for r in failures]
            + [""]
        )
    text += [f"![{f}]({f})" for f in figures]
    write_bytes_atomic(out / "report.md", ("\n".join(text) + "\n").encode())
    write_bytes_atomic(out / "summary.csv", csv_text(rows).encode())
    return table


def plot(out: Path, records: list[dict[str, Any]], rows: list[dict[str, Any]]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names: list[str] = []
    ok = [r for r in records if r["status"] == "ok"]
    scenarios = sorted({r["spec"]["scenario"] for r in ok})
    if not scenarios:
        return names
    # learning curves
    curves = [r for r in ok if r.get("training") and r["training"]["curve"]]
    if curves:
        fig, axes = plt.subplots(
            1, len(scenarios), figsize=(4.5 * len(scenarios), 3.6), squeeze=False
        )
        for ax, scenario in zip(axes[0], scenarios, strict=True):
            by_agent: dict[str, list[list[dict[str, Any]]]] = defaultdict(list)
            for r in curves:
                if r["spec"]["scenario"] == scenario:
                    by_agent[r["spec"]["agent"]].append(r["training"]["curve"])
            for agent, runs in sorted(by_agent.items()):
                n = min(len(c) for c in runs)
                games = [runs[0][i]["games"] for i in range(n)]
                rates = np.array(
                    [[figure(c[i].get("capture_rate")) for i in range(n)] for c in runs]
                )
                with warnings.catch_warnings():  # a point missing in every run stays NaN
                    warnings.simplefilter("ignore", RuntimeWarning)
                    ax.plot(games, np.nanmean(rates, 0), label=agent)
                    if len(runs) > 1:
                        low, high = np.nanmin(rates, 0), np.nanmax(rates, 0)
                        ax.fill_between(games, low, high, alpha=0.2)
            ax.set_title(scenario)
            ax.set_xlabel("training games")
            ax.set_ylabel("capture rate")
            ax.set_ylim(-0.02, 1.02)
            ax.legend(fontsize=7)
        fig.tight_layout()
        names.append(save_figure(fig, out / "learning_curves.png"))
        plt.close(fig)
    # capture rate and time ratio with intervals
    for metric, label, name in (
        ("capture_rate", "capture rate", "capture_rate.png"),
        ("mean_time_ratio", "capture time / optimal", "time_ratio.png"),
    ):
        fig, axes = plt.subplots(
            1, len(scenarios), figsize=(4.5 * len(scenarios), 3.6), squeeze=False
        )
        drawn = False
        for ax, scenario in zip(axes[0], scenarios, strict=True):
            sel = [
                row
                for row in rows
                if row["scenario"] == scenario and np.isfinite(row[metric]["mean"])
            ]
            if not sel:
                ax.set_visible(False)
                continue
            drawn = True
            means = [row[metric]["mean"] for row in sel]
            lo = [row[metric]["mean"] - row[metric]["ci_low"] for row in sel]
            hi = [row[metric]["ci_high"] - row[metric]["mean"] for row in sel]
            ax.bar(range(len(sel)), means, yerr=[lo, hi], capsize=3, color="tab:blue")
            ax.set_xticks(
                range(len(sel)), [row["agent"] for row in sel], rotation=45, ha="right", fontsize=7
            )
            ax.set_title(scenario)
            ax.set_ylabel(label)
            if metric == "mean_time_ratio":
                ax.set_ylim(min(0.98, *means) - 0.01, max(means) + 0.02)
        if drawn:
            fig.tight_layout()
            names.append(save_figure(fig, out / name))
        plt.close(fig)
    # trajectories from each scenario's test start
    first_seed = min(x["spec"]["seed"] for x in ok)
    tests = [r for r in ok if r.get("test_start") and r["spec"]["seed"] == first_seed]
    shown = sorted({r["spec"]["scenario"] for r in tests})
    if shown:
        fig, axes = plt.subplots(1, len(shown), figsize=(6.5 * len(shown), 5.5), squeeze=False)
        for ax, scenario in zip(axes[0], shown, strict=True):
            _draw_test_start(ax, scenario, [r for r in tests if r["spec"]["scenario"] == scenario])
        fig.tight_layout()
        names.append(save_figure(fig, out / "trajectories.png"))
        plt.close(fig)
    return names


def _draw_test_start(ax: Any, scenario_name: str, tests: list[dict[str, Any]]) -> None:
    """The paths of ``tests`` (records of one scenario) from its test start: each pursuer's,
    the evader's (one line when it follows the same path in every game, else each game's in
    its pursuer's colour), and the arena and target of the scenario's game."""
    try:
        scenario: Any = get_scenario(scenario_name)
        cfg, opponent = scenario.config(), scenario.opponent
    except ValueError:  # a plug-in no longer importable: its paths only
        scenario, cfg, opponent = None, None, "scenario unavailable"
    evaders = [np.array(r["test_start"]["paths"]["evader_0"]) for r in tests]
    longest = max(evaders, key=len)
    same = all(np.allclose(e, longest[: len(e)]) for e in evaders)
    if same:
        ax.plot(longest[:, 0], longest[:, 1], "k--", label=f"evader ({opponent})")
    for r, e in zip(tests, evaders, strict=True):
        p = np.array(r["test_start"]["paths"]["pursuer_0"])
        time_s = figure(r["test_start"]["time"])
        label = f"{r['spec']['agent']}: {r['test_start']['outcome']} {time_s:.2f} s"
        line = ax.plot(p[:, 0], p[:, 1], label=label)[0]
        if not same:
            ax.plot(e[:, 0], e[:, 1], "--", color=line.get_color(), linewidth=0.8)
    if not same:
        ax.plot([], [], "k--", linewidth=0.8, label=f"evader ({opponent}), dashed")
    if cfg is not None:
        x0, y0, x1, y1 = cfg.arena
        if cfg.target is not None:
            ax.plot(*cfg.target, "go", markersize=10, label="target")
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.4")
    ax.set_aspect("equal")
    test_start = scenario.test_start if scenario is not None else "test"
    ax.set_title(f"{scenario_name}: from the {test_start!r} start")
    ax.legend(fontsize=7, loc="lower right")


def save_figure(fig: Any, path: Path, dpi: int = 100) -> str:
    """Write a matplotlib figure as a PNG, atomically; returns the file's name."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    write_bytes_atomic(path, buffer.getvalue())
    return path.name
