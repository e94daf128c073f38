"""The benchmark's reports: what produced them, their folders, resume of any suite, the CSV's
per-seed values and robustness columns, the figures' sizes and colours."""

from __future__ import annotations

import csv
import io
import json
import shutil
import struct
from pathlib import Path

import pytest

from agents.registry import available
from benchmarks import run as bench
from benchmarks.figures import agent_style
from benchmarks.report import csv_text, robustness_table, summarise_runs

FIXED = ["--suite", "quick", "--agents", "pn,pure_pursuit,optimal", "--scenarios", "classic_1v1,pursuit_2v1",
         "--executor", "serial", "--no-progress"]  # fmt: skip
"""Five cheap runs (fixed laws against the scripted side), an ad-hoc run of the quick suite."""


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("reports") / "out"
    return out, bench.main([*FIXED, "--out", str(out)])


def _png_size(path: Path) -> tuple[int, int]:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return width, height


def test_the_report_says_what_produced_it_and_defines_its_metrics(swept):
    out, _ = swept
    report = (out / "report.md").read_text()
    for text in (
        "suite: **quick (ad hoc)**",
        "agents: optimal, pn, pure_pursuit",  # optimal: skipped in the classic game
        "scenarios: classic_1v1, pursuit_2v1",
        "seeds: 0",
        "paper-track budget: 40 games",
        "evaluation: 30 starts",
        "twocars ",
        "numpy ",
        "pymunk ",
        "torch ",
        "stable-baselines3 ",
        "cores",
        "date: 20",
        "command: `python -m benchmarks.run --suite quick --agents pn,pure_pursuit,optimal",
        "- optimal x classic_1v1: ",
        "BCa bootstrap interval",
        "over seeds, not seeds x starts",
        "`--suite full` (10 seeds)",
        "**escape rate**",
        "**time / optimal**",
        "optimal solver",
        "## Skipped combinations",
        "## Scenarios and their references",
        "- **pursuit_2v1**: reference: the pursuers' best routes",
        "played by `optimal`",
        "`baselines.team:winnable` kept 30 of ",
    ):
        assert text in report, text
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["suite"] == "quick (ad hoc)" and meta["seeds"] == [0] and meta["n_eval"] == 30
    assert all(": " in s for s in meta["skipped"])  # each with its reason


def test_an_ad_hoc_run_writes_its_own_folder_not_the_suites(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bench.main([*FIXED[:4], "--scenarios", "classic_1v1", *FIXED[6:]])
    folders = [p.name for p in (tmp_path / "results").iterdir()]
    assert len(folders) == 1 and folders[0].startswith("quick-adhoc-"), folders
    assert not (tmp_path / "results" / "quick").exists()
    assert (tmp_path / "results" / folders[0] / "report.md").exists()


def test_resume_of_an_ad_hoc_run_needs_its_folder(capsys):
    with pytest.raises(SystemExit) as exit_info:
        bench.main([*FIXED, "--resume"])
    assert exit_info.value.code == 2
    assert "--out FOLDER --resume" in capsys.readouterr().err


def test_resume_resumes_the_suite_that_wrote_the_folder(swept, tmp_path):
    out, records = swept
    shutil.copytree(out, tmp_path / "out")
    plan = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert plan["suite"] == "quick" and plan["suite_plan"]["n_eval"] == 30
    # no --suite (the default's would be 200 starts and 3 seeds): the folder's plan is resumed
    again = bench.main(["--out", str(tmp_path / "out"), "--resume", "--executor", "serial",
                        "--no-progress"])  # fmt: skip
    assert [r["wall_time_s"] for r in again] == [r["wall_time_s"] for r in records]  # kept
    assert all(r["spec"]["n_eval"] == 30 for r in again)
    assert "suite: **quick (ad hoc)**" in (tmp_path / "out" / "report.md").read_text()


def test_report_writes_a_part_run_suites_report_saying_what_is_missing(swept, tmp_path, capsys):
    from benchmarks import readme_results as rr

    out, _ = swept
    part = tmp_path / "part"
    shutil.copytree(out, part)
    for name in ("report.md", "metadata.json"):
        (part / name).unlink()
    (part / "runs" / "pn__pursuit_2v1__seed0.json").unlink()  # an interrupted suite
    plan = (part / "plan.json").read_bytes()
    records = bench.main(["--out", str(part), "--report"])
    assert len(records) == 4 and len(list((part / "runs").glob("*.json"))) == 4  # none run
    assert (part / "plan.json").read_bytes() == plan  # the plan is the suite's, untouched
    report = (part / "report.md").read_text()
    assert "**partial: 4 of the suite's 5 runs have finished**" in report
    assert "complete: classic_1v1; begun: pursuit_2v1 (2 of 3)" in report
    assert "| classic_1v1 | pn |" in report and "| pursuit_2v1 |" not in report  # no part means
    assert f"`python -m benchmarks.run --out {part} --resume`" in report
    groups = json.loads((part / "metadata.json").read_text())["complete_groups"]
    assert ["classic_1v1", "pn", "paper"] in groups  # every seed's run of it finished
    assert ["pursuit_2v1", "pn", "paper"] not in groups and len(groups) == 4
    assert "executor:" not in report  # runs of several sweeps: no one executor to name
    readme = tmp_path / "README.md"
    readme.write_text(f"{rr.BEGIN}\n{rr.END}\n")
    rr.main([str(part), "--readme", str(readme), "--figures", str(tmp_path / "docs")])
    assert "**4 of its 5 runs so far**" in readme.read_text()
    assert "have all finished: `classic_1v1`" in readme.read_text()
    assert "`pursuit_2v1`" not in readme.read_text()
    assert "partial" not in (out / "report.md").read_text()  # a whole suite's says nothing
    with pytest.raises(SystemExit, match="no suite wrote"):
        bench.main(["--out", str(tmp_path / "nothing"), "--report"])
    with pytest.raises(SystemExit):
        bench.main(["--out", str(part), "--report", "--agents", "pn"])
    assert "--out FOLDER --report alone" in capsys.readouterr().err


def test_the_interrupt_message_gives_the_exact_resume_command(tmp_path, monkeypatch, capsys):
    from benchmarks import sweep

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt
        yield  # a generator, as _map is

    monkeypatch.setattr(sweep, "_map", interrupted)
    with pytest.raises(KeyboardInterrupt):
        bench.main([*FIXED, "--out", str(tmp_path / "my run")])
    err = capsys.readouterr().err
    assert f"python -m benchmarks.run --out '{tmp_path / 'my run'}' --resume" in err


def _record(agent: str, seed: int, rate: float, robustness: dict) -> dict:
    spec = {"agent": agent, "scenario": "paper_1v1", "seed": seed}
    metrics = {"capture_rate": rate, "escape_rate": 1 - rate, "mean_capture_time": 4.0,
               "mean_time_ratio": None, "train_wall_time_s": 1.0, "env_steps": 100}  # fmt: skip
    return {"spec": spec, "status": "ok", "metrics": metrics, "robustness": robustness}


def test_csv_has_per_seed_values_and_robustness_columns_in_a_fixed_order():
    lag, noise = {"capture_rate": 0.5}, {"capture_rate": 0.25}
    records = [  # the first record lacks a disturbance, the second has them in another order
        _record("facl", 1, 0.75, {"actuator lag": lag}),
        _record("facl", 0, 0.5, {"actuator lag": lag, "camera noise": noise}),
        _record("pn", 0, 1.0, {"camera noise": noise, "actuator lag": lag}),
    ]
    for order in (records, records[::-1]):
        rows = list(csv.DictReader(io.StringIO(csv_text(summarise_runs(order), order))))
        header = list(rows[0])
        assert header.index("capture_rate_camera_noise") < header.index(
            "capture_rate_actuator_lag"
        )  # the runner's order, whichever record comes first
        facl = rows[0]
        assert facl["seed_list"] == "0;1" and facl["capture_rate_per_seed"] == "0.5;0.75"
        assert facl["capture_rate_camera_noise_per_seed"] == "0.25;"  # seed 1: missing
        assert facl["capture_rate_ci_low"] == "0.5"  # two values: BCa spans them
        assert rows[1]["capture_rate_ci_low"] == ""  # one value: no interval
        table = robustness_table(order)
        assert table.splitlines()[0] == "| agent | track | none | camera noise | actuator lag |"


def test_figures_read_at_page_width(swept):
    out, _ = swept
    pngs = sorted(out.glob("*.png"))
    assert "capture_rate.png" in {p.name for p in pngs}  # the others: test_benchmark's sweep
    for png in pngs:
        width, height = _png_size(png)
        assert width <= 1700 and height <= 1700, (png.name, width, height)
    assert "![capture_rate.png](capture_rate.png)" in (out / "report.md").read_text()


def test_a_figures_panels_start_just_under_its_title():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.figures import _finish, _grid

    title = "a title long enough to wrap over two lines of the figure: " * 2
    fig, (ax,) = _grid(plt, 1, 3.4, title)
    ax.bar(range(11), [0.5] * 11)  # long rotated tick labels, as the bar figures have
    ax.set_xticks(range(11), ["qlearning_batched (converged)"] * 11, rotation=30, ha="right")
    ax.set_title("paper_1v1")
    _finish(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title_bottom = fig._suptitle.get_window_extent(renderer).y0 / fig.dpi
    panel_top = ax.title.get_window_extent(renderer).y1 / fig.dpi
    assert fig.title_lines == 2 and 0 < title_bottom - panel_top < 0.4  # inches: no band
    plt.close(fig)


def test_log_scale_env_step_ticks_read_as_counts():
    from benchmarks.figures import _compact

    labels = [_compact(x) for x in (50, 5000, 20000, 1.5e5, 2e6, 1e7)]
    assert labels == ["50", "5k", "20k", "150k", "2M", "10M"]


def test_each_agent_keeps_one_colour_and_marker():
    from benchmarks.figures import PALETTE

    styles = {a: agent_style(a) for a in available()}
    assert len(set(styles.values())) == len(styles)  # distinct colour and marker pairs
    if len(styles) <= len(PALETTE):  # and distinct colours while there are enough
        assert len({c for c, _ in styles.values()}) == len(styles)
    assert all(agent_style(a) == s for a, s in styles.items())  # the same every time
    assert agent_style("mymodule:MyAgent") == agent_style("mymodule:MyAgent")  # plug-ins too


def test_the_readme_results_section_is_generated_from_a_suites_folder(swept, tmp_path, capsys):
    from benchmarks import readme_results as rr

    out, _ = swept
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n\n{rr.BEGIN}\ntyped in\n{rr.END}\n\nafter\n")
    text = rr.main([str(out), "--readme", str(readme), "--figures", str(tmp_path / "docs")])
    written = readme.read_text()
    assert written.startswith("# title\n\nbefore\n\n") and written.endswith("\n\nafter\n")
    assert "typed in" not in written and text in written
    rows = {(r["scenario"], r["agent"]): r for r in summarise_runs(rr.load(out)[0])}
    pn = rows[("classic_1v1", "pn")]["capture_rate"]["mean"]  # the first scenario: headline
    assert f"| `pn` | {pn:.3f} |" in written
    assert "--suite quick --agents pn,pure_pursuit,optimal" in written  # how to regenerate
    assert (tmp_path / "docs" / "capture_rate.png").read_bytes() == (
        out / "capture_rate.png"
    ).read_bytes()
    assert "](docs/capture_rate.png)" in written
    rr.main([str(out), "--readme", str(readme), "--figures", str(tmp_path / "docs")])
    assert readme.read_text() == written  # regenerating changes nothing
    readme.write_text("no markers\n")
    for folder, named in (
        (out, "no results section"),
        (tmp_path / "nothing", "run the suite first"),
    ):
        with pytest.raises(SystemExit):  # a one-line error naming the problem
            rr.main([str(folder), "--readme", str(readme)])
        assert named in capsys.readouterr().err
    assert readme.read_text() == "no markers\n"


def test_the_readme_headline_puts_exploitability_beside_the_capture_rate():
    from benchmarks.readme_results import headline_table

    def record(scenario: str, agent: str, seed: int, rate: float, exploit: float | None):
        r = _record(agent, seed, rate, {})
        r["spec"]["scenario"] = scenario
        if exploit is not None:
            r["metrics"]["exploitability"] = exploit
        return r

    records = [
        record("paper_1v1", "pn", 0, 1.0, None),
        record("best_response", "pn", 0, 1.0, 0.25),
        record("paper_1v1", "facl", 0, 0.5, None),
        record("paper_1v1", "facl", 1, 0.75, None),
        record("best_response", "facl", 0, 0.5, 0.1),
        record("best_response", "facl", 1, 0.75, 0.3),
    ]
    lines = headline_table(summarise_runs(records), "paper_1v1", "best_response").splitlines()
    assert lines[0].startswith(
        "| agent | paper: capture | paper: time / optimal | paper: exploitability"
    )
    facl, pn = lines[2], lines[3]
    assert facl.startswith("| `facl` | 0.625 [0.500, 0.750] | - | 0.200 [0.100, 0.300] |")
    assert pn.startswith("| `pn` | 1.000 | - | 0.250 |")


def test_a_part_run_exploited_scenario_shows_the_pursuers_whose_runs_have_all_finished(
    monkeypatch, tmp_path
):
    from benchmarks import readme_results as rr

    def record(scenario: str, agent: str, seed: int, rate: float, exploit: float | None = None):
        r = _record(agent, seed, rate, {})
        r["spec"].update(scenario=scenario, track="paper")
        if exploit is not None:
            r["metrics"]["exploitability"] = exploit
        return r

    records = [
        record("paper_1v1", "pn", 0, 1.0),
        record("paper_1v1", "facl", 0, 0.5),
        record("paper_1v1", "facl", 1, 0.75),
        record("best_response", "pn", 0, 1.0, 0.25),
        record("best_response", "facl", 0, 0.5, 0.1),  # facl's seed 1 there: not yet run
    ]
    meta = {
        "suite": "full", "runs": 6, "finished": 5, "seeds": [0, 1], "n_eval": 10,
        "date": "today", "machine": "here", "versions": {}, "command": "python -m ...",
        "finished_by_scenario": {"paper_1v1": [3, 3], "best_response": [2, 3]},
        "complete_groups": [["paper_1v1", "pn", "paper"], ["paper_1v1", "facl", "paper"],
                            ["best_response", "pn", "paper"]],
    }  # fmt: skip
    monkeypatch.setattr(rr, "load", lambda folder: (records, meta))
    text = rr.section(tmp_path, tmp_path / "docs", tmp_path)
    assert "| `pn` | 1.000 | - | 0.250 |" in text  # every seed of it finished: shown
    assert "| `facl` | 0.625 [0.500, 0.750] | - | - |" in text  # one seed of two: not a mean
    assert "so far for the pursuers whose runs there have all finished: `pn` (paper)." in text
    assert text.count("`best_response`") == 1  # named as the exploited one, no table of its own


def test_the_readme_says_which_best_response_each_exploitability_comes_from():
    """The exploited scenario's runs kept different best responses: the section names the
    most common, then each agent and track that kept another (a looser bound, to be seen)."""
    from benchmarks.readme_results import kept_responses

    def record(agent: str, seed: int, learner: str, track: str = "paper") -> dict:
        r = _record(agent, seed, 1.0, {})
        r["spec"].update(scenario="best_response", track=track)
        r["exploit"] = {"learner": learner}
        return r

    records = [
        record("pn", 0, "search"),
        record("facl", 0, "search"),
        record("facl", 1, "ppo"),
        record("ppo", 0, "search", "converged"),
        record("optimal", 0, "facl"),
        _record("pn", 0, 1.0, {}),  # another scenario's run: not counted
    ]
    text = kept_responses(records, "best_response")
    assert text.startswith("The best response kept in `best_response` (`search`: the planning")
    assert text.endswith(
        ": `search` in 3 of its 5 runs; `facl` (paper, 2 runs): `ppo` 1, `search` 1; "
        "`optimal` (paper, 1 run): `facl` 1."
    )
    assert kept_responses(records[:1], "best_response").endswith(": `search` in 1 of its 1 runs.")
    assert kept_responses(records[-1:], "best_response") == ""


def test_the_capture_rate_figure_shows_an_exploited_scenario_against_its_best_response(
    tmp_path, monkeypatch
):
    """The exploited scenario's panel draws the capture rate against the best response found
    (``br_capture_rate``), titled so; the others the capture rate itself. Its learning curve
    is the pursuer's own training, before any best response: titled so. Its time ratio
    (games against the scripted evader, the other scenario's) has no panel."""
    import matplotlib

    matplotlib.use("Agg")
    from benchmarks import figures

    def record(scenario: str, seed: int, rate: float, beaten: float | None = None) -> dict:
        r = _record("pn", seed, rate, {})
        r["spec"].update(scenario=scenario, track="paper")
        if beaten is not None:
            r["metrics"].update(br_capture_rate=beaten, exploitability=rate - beaten)
        return r

    records = [record("paper_1v1", 0, 1.0), record("best_response", 0, 1.0, 0.75)]
    for r in records:
        curve = [{"games": g, "env_steps": 65 * g, "capture_rate": 0.5} for g in (10, 20)]
        r["training"] = {"games": 20, "env_steps": 1300, "wall_time_s": 1.0, "curve": curve}
        r["metrics"]["mean_time_ratio"] = 1.1
    drawn, curves, ratios = {}, set(), set()

    def keep(fig, path):  # the figure's panels: title -> bar heights
        titles = {ax.get_title(): [b.get_height() for b in ax.patches] for ax in fig.axes}
        if path.name == "capture_rate.png":
            drawn.update(titles)
        if path.name == "learning_curves.png":
            curves.update(titles)
        if path.name == "time_ratio.png":
            ratios.update(t for t in titles if t)
        return path.name

    monkeypatch.setattr(figures, "save_figure", keep)
    figures.plot(tmp_path, records, summarise_runs(records))
    assert drawn == {"best_response: against the best response found": [0.75], "paper_1v1": [1.0]}
    assert curves == {"best_response: the pursuers' training", "paper_1v1"}
    assert ratios == {"paper_1v1"}
