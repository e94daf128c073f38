"""The sweep's report: what produced it, the metrics' definitions, a table over seeds (mean and
95% BCa bootstrap interval), the robustness tables, a CSV with the per-seed values, and PNG
figures 1600 px wide (a colour and marker per agent, the same in every figure)."""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.comparison import cell as _cell
from benchmarks.comparison import converged_budgets, tracks_table
from benchmarks.figures import plot, save_figure
from benchmarks.provenance import partial_lines
from benchmarks.records import figure
from benchmarks.stats import aggregate
from twocars.io import write_bytes_atomic, write_json_atomic

__all__ = [
    "COLUMNS",
    "csv_text",
    "figure",
    "markdown_table",
    "robustness_table",
    "save_figure",
    "summarise_runs",
    "write_report",
]

_TRACK_ORDER = {"both": 0, "paper": 1, "converged": 2}
COLUMNS = (
    ("capture_rate", "capture rate", "{:.3f}"),
    ("escape_rate", "escape rate", "{:.3f}"),
    ("mean_capture_time", "capture time (s)", "{:.2f}"),
    ("mean_time_ratio", "time / optimal", "{:.4f}"),
    ("train_wall_time_s", "train time (s)", "{:.1f}"),
    ("env_steps", "env-steps", "{:.0f}"),
    ("exploitability", "exploitability", "{:.3f}"),
)

DRAWN = ("br_capture_rate",)
"""Metrics aggregated into the rows for the figures but not tabled: the capture rate against
the best response found (an exploited scenario's capture-rate panel shows it)."""


def track_of(record: dict[str, Any]) -> str:
    """The track a record stands for: its spec's (``"paper"`` for records written before
    there were tracks), or ``"both"`` for an ok run that trained nothing (a fixed law against
    a fixed opponent: the same on either track)."""
    if record["status"] == "ok" and record.get("training") is None:
        return "both"
    return str(record["spec"].get("track", "paper"))


def summarise_runs(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (scenario, agent, track): every metric aggregated over the finished
    seeds."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    failed: dict[tuple[str, str, str], int] = defaultdict(int)
    for r in records:
        key = (r["spec"]["scenario"], r["spec"]["agent"], track_of(r))
        if r["status"] == "ok":
            groups[key].append(r)
        else:
            failed[key] += 1
    rows = []
    for key in sorted(set(groups) | set(failed), key=lambda k: (k[0], k[1], _TRACK_ORDER[k[2]])):
        runs = sorted(groups.get(key, []), key=lambda r: r["spec"]["seed"])
        row: dict[str, Any] = {
            "scenario": key[0],
            "agent": key[1],
            "track": key[2],
            "seeds": len(runs),
            "failed": failed[key],
            "seed_list": [r["spec"]["seed"] for r in runs],
        }
        for metric in (*(m for m, _, _ in COLUMNS), *DRAWN):
            row[metric] = aggregate([figure(r["metrics"].get(metric)) for r in runs])
        rows.append(row)
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    header = ["scenario", "agent", "track", "seeds", *[label for _, label, _ in COLUMNS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        seeds = f"{row['seeds']}" + (f" ({row['failed']} failed)" if row["failed"] else "")
        cells = [row["scenario"], row["agent"], row.get("track", "paper"), seeds]
        cells += [_cell(row[m], fmt) for m, _, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def robustness_labels(records: list[dict[str, Any]]) -> list[str]:
    """The disturbances of ``records``, in a fixed order: the runner's (``DISTURBANCES``),
    then any others sorted (the same columns whichever record comes first, on resume too)."""
    from benchmarks.runner import DISTURBANCES

    found = {d for r in records if r["status"] == "ok" for d in r.get("robustness") or {}}
    return [d for d in DISTURBANCES if d in found] + sorted(found - set(DISTURBANCES))


def robustness_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (scenario, agent) with robustness figures: the capture rate without ("none") and
    under each disturbance (``robustness_labels``), aggregated over seeds."""
    runs = [r for r in records if r["status"] == "ok" and r.get("robustness")]
    labels = robustness_labels(runs)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in sorted(runs, key=lambda r: r["spec"]["seed"]):
        groups[(r["spec"]["scenario"], r["spec"]["agent"], track_of(r))].append(r)
    rows = []
    for (scenario, agent, track), rs in sorted(
        groups.items(), key=lambda kv: (kv[0][0], kv[0][1], _TRACK_ORDER[kv[0][2]])
    ):
        rates = {"none": aggregate([figure(x["metrics"].get("capture_rate")) for x in rs])}
        for d in labels:
            rates[d] = aggregate(
                [figure(x["robustness"].get(d, {}).get("capture_rate")) for x in rs]
            )
        rows.append({"scenario": scenario, "agent": agent, "track": track, "rates": rates})
    return rows


def robustness_table(records: list[dict[str, Any]]) -> str:
    """Capture rate per agent without and under each disturbance (mean over seeds)."""
    rows = robustness_rows(records)
    if not rows:
        return ""
    labels = list(rows[0]["rates"])
    lines = ["| agent | track | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 2)]
    for row in rows:
        cells = [_cell({**row["rates"][d], "n": 1}, "{:.3f}") for d in labels]  # means only
        lines.append(f"| {row['agent']} | {row['track']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_values(values: list[float]) -> str:
    return ";".join("" if not np.isfinite(v) else repr(float(v)) for v in values)


def csv_text(rows: list[dict[str, Any]], records: list[dict[str, Any]] | None = None) -> str:
    """One line per (scenario, agent, track): per metric the mean, the BCa interval (empty where
    undefined) and the per-seed values (``;``-separated, in the order of ``seed_list``);
    then the capture rate under each disturbance (``robustness_labels``' order)."""
    robust = {
        (r["scenario"], r["agent"], r["track"]): r["rates"] for r in robustness_rows(records or [])
    }
    labels = robustness_labels(records or [])
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    header = ["scenario", "agent", "track", "seeds", "failed", "seed_list"]
    for m, _, _ in COLUMNS:
        header += [m, f"{m}_ci_low", f"{m}_ci_high", f"{m}_per_seed"]
    for d in labels:
        name = "capture_rate_" + d.replace(" ", "_")
        header += [name, f"{name}_per_seed"]
    writer.writerow(header)

    def num(v: float) -> str:
        return repr(float(v)) if np.isfinite(v) else ""

    for row in rows:
        line = [row["scenario"], row["agent"], row["track"], row["seeds"], row["failed"]]
        line.append(";".join(map(str, row.get("seed_list", []))))
        for m, _, _ in COLUMNS:
            agg = row[m]
            line += [num(agg["mean"]), num(agg["ci_low"]), num(agg["ci_high"])]
            line.append(_seed_values(agg.get("values", [])))
        rates = robust.get((row["scenario"], row["agent"], row["track"]), {})
        for d in labels:
            agg = rates.get(d)
            line += ["", ""] if agg is None else [num(agg["mean"]), _seed_values(agg["values"])]
        writer.writerow(line)
    return buffer.getvalue()


DEFINITIONS = (
    "- **capture rate**: the fraction of the evaluation games (one per evaluation start, "
    "per evader) that end with the evader captured.",
    "- **escape rate**: the fraction that end with the evader escaped: it reached its target, "
    "or every pursuer left the arena. Games that time out are neither.",
    "- **capture time (s)**: the mean game time of the captures (simulated seconds).",
    "- **time / optimal**: per start on which every evader was captured, the time of the last "
    "capture over the scenario's reference time from the same start (the reference agent's "
    "time: the optimal solver's, see the scenarios below), averaged; 1 is the reference, `-` "
    "where the scenario has none (its opponent is not the evader the solver predicts).",
    "- **train time (s)**: the wall-clock training time of a run (evaluations excluded).",
    "- **env-steps**: the environment steps played in training.",
    "- **track**: `paper` (the paper's budget, 1100 games), `converged` (the learner's "
    "declared env-steps and settings, `agents.tracks`), or `both` for a run that trains "
    "nothing (a fixed law against a fixed opponent: the same on either track).",
)


def scenario_lines(records: list[dict[str, Any]]) -> list[str]:
    """Per scenario of ``records`` (the first ok record naming them): its reference, and the
    share of candidate starts its filter kept (for the N-player games: the share the
    reference wins)."""
    seen: dict[str, dict[str, Any]] = {}
    for r in records:
        if r["status"] == "ok" and "reference" in r:
            seen.setdefault(r["spec"]["scenario"], r)
    lines = []
    for name, r in seen.items():
        ref = r["reference"]
        text = f"- **{name}**: reference: {ref['note'] or 'none'}"
        if ref["solver"]:
            text += f" (solver `{ref['solver']}`, played by `{ref['agent']}`)"
        starts = r.get("starts")
        if starts and starts["filter"]:
            share = starts["kept"] / starts["tried"] if starts["tried"] else float("nan")
            text += (
                f"; evaluation starts: `{starts['filter']}` kept {starts['kept']} of "
                f"{starts['tried']} candidates meeting conditions 1-2 ({share:.1%})"
            )
        lines.append(text + ".")
    return lines


def _about(meta: dict[str, Any], rows: list[dict[str, Any]]) -> list[str]:
    seeds = meta["seeds"]
    n = len(seeds)
    interval = (
        f"Each figure is the mean over the run seeds ({n}: {', '.join(map(str, seeds))}); the "
        "interval in brackets is the 95% BCa bootstrap interval (`scipy.stats.bootstrap`) "
        "over the seeds, each seed's figure being itself a mean over the evaluation starts "
        "(so the interval is over seeds, not seeds x starts). A fixed law against a fixed "
        "law runs once (every seed would give the same record); where there is one value, "
        "or all seeds agree, BCa is undefined and the value is shown alone."
    )
    if n < 10:
        interval += (
            f" With {n} seed{'s' if n != 1 else ''} the interval is a rough guide (3 seeds "
            "give 10 distinct bootstrap means): the headline figures come from "
            "`--suite full` (10 seeds)."
        )
    v = meta["versions"]
    lines = [
        "## What produced this report",
        "",
        f"- suite: **{meta['suite']}**; {meta['runs']} runs; command: `{meta['command']}`",
        *partial_lines(meta),
        f"- agents: {', '.join(meta['agents'])}",
        f"- scenarios: {', '.join(meta['scenarios'])}",
        f"- seeds: {', '.join(map(str, seeds))}",
        f"- tracks: {', '.join(meta.get('tracks', ['paper']))}",
        f"- paper-track budget: {meta['budget']} games per learning run; learning curve: "
        f"every {meta['curve_every']} games on the first {meta['curve_games']} evaluation "
        "starts",
        *converged_budgets(meta),
        f"- evaluation: {meta['n_eval']} starts per scenario (the same seeded set for every "
        "agent and seed)",
        "- versions: " + ", ".join(f"{k} {v[k]}" for k in v),
        f"- machine: {meta['machine']}"
        + (f"; executor: {meta['executor']}" if meta["executor"] else ""),  # (--report: none)
        f"- date: {meta['date']}"
        + (
            f"; sweep wall time {meta['wall_time_s']:.1f} s (runs resumed are not counted)"
            if np.isfinite(meta.get("wall_time_s", float("nan")))
            else ""
        ),
        "",
        interval,
        "",
        "## Metrics",
        "",
        *DEFINITIONS,
        "",
    ]
    if meta["skipped"]:
        lines += ["## Skipped combinations", ""] + [f"- {s}" for s in meta["skipped"]] + [""]
    return lines


def write_report(
    out: Path, records: list[dict[str, Any]], title: str, meta: dict[str, Any] | None = None
) -> str:
    """Write report.md, summary.csv and the plots; returns the markdown table. ``meta``
    (``metadata``): what produced the report, written at its head."""
    rows = summarise_runs(records)
    table = markdown_table(rows)
    figures = plot(out, records, rows, title)
    failures = [r for r in records if r["status"] != "ok"]
    robust = {
        scenario: robustness_table([r for r in records if r["spec"]["scenario"] == scenario])
        for scenario in sorted({r["spec"]["scenario"] for r in records if r.get("robustness")})
    }
    text = [f"# {title}", ""]
    if meta is not None:
        text += _about(meta, rows)
    about = scenario_lines(records)
    if about:
        text += ["## Scenarios and their references", "", *about, ""]
    text += [
        "## Results",
        "",
        "Mean over seeds, with the 95% BCa bootstrap interval in brackets.",
        "",
        table,
    ]
    scenarios = sorted({row["scenario"] for row in rows})
    for scenario in scenarios:
        compared = tracks_table(rows, scenario)
        if compared:
            text += [
                f"## The two tracks compared: {scenario}",
                "",
                "Paper track: the paper's budget (100 critic-only + 1000 games); converged "
                "track: each learner's declared budget in env-steps, with its tuned settings "
                "(`agents.tracks`). Means over seeds; a fixed law's one run fills both.",
                "",
                compared,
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
    write_bytes_atomic(out / "summary.csv", csv_text(rows, records).encode())
    if meta is not None:
        write_json_atomic(out / "metadata.json", meta)
    return table
