"""The sweep's figures, 1600 px wide at most (a page's width): grids of panels, 3 to a row,
an overall title, one legend, and a colour and marker per agent kept in every panel and
figure (``agent_style``): learning curves against env-steps and against training wall time,
capture rate and time ratio with their intervals (shared y-scales), and the paths from each
scenario's test start (axes in px)."""

from __future__ import annotations

import hashlib
import io
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any, Literal

import numpy as np

from benchmarks.records import figure
from benchmarks.scenarios import get_scenario
from twocars.io import write_bytes_atomic

PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39",
    "#7b4173", "#3182bd", "#e6550d", "#31a354", "#756bb1", "#636363",
)  # fmt: skip
"""20 colours; with the 14 markers, distinct (colour, marker) pairs for 140 agents."""
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p", "d", "8")


def agent_style(agent: str) -> tuple[str, str]:
    """The colour and marker of ``agent`` in every figure: by its place among the registered
    agents (a plug-in's by a hash of its name), so the same in every panel, figure and run."""
    from agents.registry import available

    names = sorted(available())
    if agent in names:
        k = names.index(agent)
    else:
        k = int(hashlib.sha256(agent.encode()).hexdigest(), 16)
    return PALETTE[k % len(PALETTE)], MARKERS[k % len(MARKERS)]


CONVERGED = " (converged)"
"""What a converged-track run's label adds to its agent's name."""


def run_label(record: dict[str, Any]) -> str:
    """A record's label in the figures: its agent, with ``CONVERGED`` on that track."""
    agent = str(record["spec"]["agent"])
    return agent + CONVERGED if record["spec"].get("track") == "converged" else agent


def label_style(label: str) -> tuple[str, str, Literal["-", "--"]]:
    """The colour, marker and line style of a label: its agent's colour and marker, the
    converged track's line dashed."""
    converged = label.endswith(CONVERGED)
    color, marker = agent_style(label.removesuffix(CONVERGED))
    return color, marker, "--" if converged else "-"


FIGURE_WIDTH_IN = 16.0
"""Figures are 16 in wide at 100 dpi: 1600 px, a page's width."""
MIN_WIDTH_IN = 10.0
"""A figure of one or two panels is as wide as this, so that its title and legend (an
entry per agent) fit in a few lines over it."""


def _grid(
    plt: Any,
    n: int,
    row_height: float,
    title: str,
    panel_width: float = 5.33,
    max_cols: int = 3,
    **kwargs: Any,
) -> tuple[Any, list]:
    """A figure of ``n`` panels, ``max_cols`` to a row (fewer if fewer), at most ``FIGURE_WIDTH_IN``
    wide, with ``title`` over it (wrapped to its width); the unused panels are hidden."""
    import textwrap

    cols = min(max_cols, n)
    rows = -(-n // cols)
    width = min(FIGURE_WIDTH_IN, max(MIN_WIDTH_IN, panel_width * cols))
    lines = textwrap.wrap(title, int(width * 8.5)) or [""]
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width, row_height * rows + 0.35 * len(lines)),
        squeeze=False,
        **kwargs,
    )
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    # the title's room is kept by _finish's rect (tight_layout would reserve it again)
    fig.suptitle("\n".join(lines), fontsize=13).set_in_layout(False)
    fig.title_lines = len(lines)
    return fig, flat[:n]


def _legend(fig: Any, agents: list[str]) -> None:
    """One legend for the figure, an entry per label (``run_label``), under the title."""
    from matplotlib.lines import Line2D

    handles = []
    for a in agents:
        color, marker, line = label_style(a)
        handles.append(Line2D([], [], color=color, marker=marker, linestyle=line, label=a))
    columns = max(1, min(len(agents), 8, int(fig.get_figwidth() // 2.4)))  # as wide as it
    fig.legend_rows = -(-len(agents) // columns)
    fig.set_figheight(fig.get_figheight() + 0.3 * (fig.legend_rows - 1))  # room for its rows
    below_title = (0.3 + 0.3 * fig.title_lines) / fig.get_figheight()
    fig.legend(
        handles=handles,
        loc="upper center",
        ncol=columns,
        bbox_to_anchor=(0.5, 1.0 - below_title),
        fontsize=10,
        frameon=False,
    )


def _finish(fig: Any, legend: bool = False) -> None:
    """Lay the panels out under the title (and the legend)."""
    top = 0.15 + 0.3 * fig.title_lines + (0.3 * fig.legend_rows + 0.05 if legend else 0.0)
    fig.tight_layout(rect=(0, 0, 1, 1.0 - top / fig.get_figheight()))


def _compact(x: float, _pos: Any = None) -> str:
    """A count as a tick label: 5k, 20k, 1M."""
    for scale, unit in ((1e6, "M"), (1e3, "k")):
        if x >= scale:
            return f"{x / scale:g}{unit}"
    return f"{x:g}"


def _plain(x: float, _pos: Any = None) -> str:
    return f"{x:g}"


def _curve_x(run: dict[str, Any], point: dict[str, Any], axis: str) -> float:
    """A curve point's env-steps or training wall time (older records without them: in
    proportion to its games)."""
    if axis in point:
        return figure(point[axis])
    training = run["training"]
    share = point["games"] / training["games"] if training["games"] else float("nan")
    return figure(training[axis]) * share


def drawn(scenario: str, metric: str) -> str | None:
    """The row's metric a bar panel of ``metric`` draws: an exploited scenario's capture rate
    is the one against the best response found (``br_capture_rate``); its other figures
    (the time ratio) come from its games against the scripted evader, another scenario's
    games, so they are not drawn (None)."""
    if not get_scenario(scenario).exploited:
        return metric
    return "br_capture_rate" if metric == "capture_rate" else None


def plot(
    out: Path, records: list[dict[str, Any]], rows: list[dict[str, Any]], title: str = ""
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    names: list[str] = []
    ok = [r for r in records if r["status"] == "ok"]
    scenarios = sorted({r["spec"]["scenario"] for r in ok})
    if not scenarios:
        return names
    prefix = f"{title}: " if title else ""
    # learning curves, against env-steps and against training wall time
    curves = [r for r in ok if r.get("training") and r["training"]["curve"]]
    curve_scenarios = sorted({r["spec"]["scenario"] for r in curves})
    for axis, xlabel, name in (
        ("env_steps", "training env-steps", "learning_curves.png"),
        ("wall_time_s", "training wall-clock time (s)", "learning_curves_time.png"),
    ):
        if not curves:
            break
        fig, axes = _grid(
            plt,
            len(curve_scenarios),
            3.6,
            f"{prefix}learning curves (capture rate on the curve's evaluation starts; "
            "line: mean over seeds, band: min-max)",
            sharey=True,
        )
        agents_drawn: set[str] = set()
        every_x = [_curve_x(r, c, axis) for r in curves for c in r["training"]["curve"]]
        finite_x = [x for x in every_x if np.isfinite(x)]
        log_x = bool(finite_x) and min(finite_x) > 0 and max(finite_x) > 20 * min(finite_x)
        for ax, scenario in zip(axes, curve_scenarios, strict=True):
            by_agent: dict[str, list[dict[str, Any]]] = defaultdict(list)
            for r in curves:
                if r["spec"]["scenario"] == scenario:
                    by_agent[run_label(r)].append(r)
            for agent, runs in sorted(by_agent.items()):
                color, marker, line = label_style(agent)
                n = min(len(r["training"]["curve"]) for r in runs)
                xs = np.array(
                    [[_curve_x(r, r["training"]["curve"][i], axis) for i in range(n)] for r in runs]
                )
                rates = np.array(
                    [
                        [figure(r["training"]["curve"][i].get("capture_rate")) for i in range(n)]
                        for r in runs
                    ]
                )
                with warnings.catch_warnings():  # a point missing in every run stays NaN
                    warnings.simplefilter("ignore", RuntimeWarning)
                    x = np.nanmean(xs, 0)
                    ax.plot(
                        x, np.nanmean(rates, 0), color=color, marker=marker, markersize=5,
                        linestyle=line,
                    )  # fmt: skip
                    if len(runs) > 1:
                        low, high = np.nanmin(rates, 0), np.nanmax(rates, 0)
                        ax.fill_between(x, low, high, color=color, alpha=0.15)
                agents_drawn.add(agent)
            trained = get_scenario(scenario).exploited  # its curve: before the best response
            ax.set_title(scenario + (": the pursuers' training" if trained else ""))
            ax.set_xlabel(xlabel)
            ax.set_ylabel("capture rate")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            if log_x:  # both tracks: budgets 10-100x apart
                ax.set_xscale("log")  # ticks at 1, 2, 5 x 10^k, labelled plainly (no overlap
                ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))  # of minor labels)
                ax.xaxis.set_major_formatter(
                    FuncFormatter(_compact if axis == "env_steps" else _plain)
                )
                ax.xaxis.set_minor_formatter(NullFormatter())
            elif axis == "env_steps":
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        _legend(fig, sorted(agents_drawn))
        _finish(fig, legend=True)
        names.append(save_figure(fig, out / name))
        plt.close(fig)
    # capture rate and time ratio with intervals
    for metric, label, name in (
        ("capture_rate", "capture rate", "capture_rate.png"),
        ("mean_time_ratio", "capture time / optimal", "time_ratio.png"),
    ):
        keys = {s: drawn(s, metric) for s in scenarios}
        shown = [
            s
            for s, key in keys.items()
            if key is not None
            and any(row["scenario"] == s and np.isfinite(row[key]["mean"]) for row in rows)
        ]
        if not shown:
            continue
        fig, axes = _grid(
            plt,
            len(shown),
            3.4,
            f"{prefix}{label} (mean over seeds, bars: 95% BCa interval where defined)",
            sharey=True,
        )
        all_means = []
        agents_drawn = set()
        for ax, scenario in zip(axes, shown, strict=True):
            key = keys[scenario]
            assert key is not None
            sel = [
                row for row in rows if row["scenario"] == scenario and np.isfinite(row[key]["mean"])
            ]
            means = [row[key]["mean"] for row in sel]
            all_means += means
            labels = [
                row["agent"] + (CONVERGED if row.get("track") == "converged" else "") for row in sel
            ]
            colors = [label_style(x)[0] for x in labels]
            hatches = ["//" if x.endswith(CONVERGED) else "" for x in labels]
            ax.bar(range(len(sel)), means, color=colors, hatch=hatches)
            defined = [k for k, row in enumerate(sel) if np.isfinite(row[key]["ci_low"])]
            if defined:  # the interval where BCa defines one
                ax.errorbar(
                    defined,
                    [means[k] for k in defined],
                    yerr=[
                        [means[k] - sel[k][key]["ci_low"] for k in defined],
                        [sel[k][key]["ci_high"] - means[k] for k in defined],
                    ],
                    fmt="none",
                    ecolor="black",
                    capsize=4,
                )
            ax.set_xticks(range(len(sel)), labels, rotation=30, ha="right")
            ax.set_title(scenario + (": against the best response found" if key != metric else ""))
            ax.set_ylabel(label)
            ax.grid(axis="y", alpha=0.3)
            ax.tick_params(labelleft=True)
            agents_drawn |= set(labels)
        if metric == "mean_time_ratio":
            highs = [
                row[metric]["ci_high"]
                if np.isfinite(row[metric]["ci_high"])
                else row[metric]["mean"]
                for row in rows
                if row["scenario"] in shown and np.isfinite(row[metric]["mean"])
            ]
            axes[0].set_ylim(min(0.98, *all_means) - 0.01, max(highs) + 0.02)
        else:
            axes[0].set_ylim(0, 1.05)
        _finish(fig)
        names.append(save_figure(fig, out / name))
        plt.close(fig)
    # trajectories from each scenario's test start
    first_seed = min(x["spec"]["seed"] for x in ok)
    tests = [r for r in ok if r.get("test_start") and r["spec"]["seed"] == first_seed]
    shown = sorted({r["spec"]["scenario"] for r in tests})
    if shown:
        fig, axes = _grid(
            plt,
            len(shown),
            5.0,
            f"{prefix}paths from each scenario's test start (seed {first_seed}; a marker at "
            "each pursuer's end)",
            panel_width=8.0,
            max_cols=2,
        )
        for ax, scenario in zip(axes, shown, strict=True):
            _draw_test_start(ax, scenario, [r for r in tests if r["spec"]["scenario"] == scenario])
        _finish(fig)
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
        label = f"{run_label(r)}: {r['test_start']['outcome']} {time_s:.2f} s"
        color, marker, line = label_style(run_label(r))
        ax.plot(p[:, 0], p[:, 1], color=color, label=label, linestyle=line)
        ax.plot(*p[-1], marker=marker, color=color, markersize=7)
        if not same:
            ax.plot(e[:, 0], e[:, 1], "--", color=color, linewidth=0.8)
    if not same:
        ax.plot([], [], "k--", linewidth=0.8, label=f"evader ({opponent}), dashed")
    if cfg is not None:
        x0, y0, x1, y1 = cfg.arena
        if cfg.target is not None:
            ax.plot(*cfg.target, "go", markersize=10, label="target")
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.4")
    ax.set_aspect("equal")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    test_start = scenario.test_start if scenario is not None else "test"
    ax.set_title(f"{scenario_name}: from the {test_start!r} start")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)


def save_figure(fig: Any, path: Path, dpi: int = 100) -> str:
    """Write a matplotlib figure as a PNG, atomically; returns the file's name."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    write_bytes_atomic(path, buffer.getvalue())
    return path.name
