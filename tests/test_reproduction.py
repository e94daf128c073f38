"""The reproduction of the paper: its report at a tiny budget (default run), and the full
run's goals behind the ``slow`` marker (``python -m pytest -m slow``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import paper


def test_paper_report_at_a_tiny_budget(tmp_path):
    results = paper.run(tmp_path, n_eval=12, games=22, progress=False)
    files = ["report.md", "results.json", "summary.csv", "trajectories.png", "surface_facl.png"]
    files += [f"{n}_seed{s}.npz" for n in ("facl", "facl_improved") for s in paper.DEFAULT_SEEDS]
    for name in files:
        assert (tmp_path / name).exists(), name
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["training"]["facl"]["games"] == 22
    assert set(saved["evaluation"]) == set(results["evaluation"])
    assert saved["evaluation"]["optimal"]["capture_rate"] == 1.0
    assert saved["evaluation"]["optimal"]["mean_time_ratio"] == pytest.approx(1.0)
    text = (tmp_path / "report.md").read_text()
    assert "Table 4" in text and "| optimal |" in text


@pytest.mark.slow
def test_full_reproduction_meets_the_goals(tmp_path):
    r = paper.run(tmp_path, progress=False)  # seeds 1-10
    ev = r["evaluation"]
    assert ev["Table 3 (untrained facl)"]["test_start"]["outcome"] != "captured"
    facl = r["spread"]["facl"]
    assert facl["seeds"] == 10
    assert facl["hits"] >= 8  # within 10 px of the paper's (129, 110) from the test start
    assert facl["capture_rate"]["mean"] >= 0.68
    assert facl["capture_rate"]["min"] > ev["Table 3 (untrained facl)"]["capture_rate"] + 0.2
    assert facl["table4_correlation"]["mean"] > 0.3
    t4 = ev["Table 4 (the paper's learned table)"]["test_start"]
    assert t4["outcome"] == "captured" and np.isclose(t4["point"][0], 150.1, atol=1.0)
    for row in r["per_seed"]["facl_improved"]:
        improved = row["evaluation"]
        assert improved["test_start"]["outcome"] == "captured"
        assert improved["test_start"]["distance_to_optimal_point"] <= 5.0
        assert improved["capture_rate"] >= 0.88 and improved["mean_time_ratio"] <= 1.03
    assert r["spread"]["facl_improved"]["capture_rate"]["mean"] >= 0.95
    assert ev["pn"]["capture_rate"] >= 0.97 and ev["optimal"]["capture_rate"] == 1.0
    assert np.isclose(r["test_start_optimal"]["time"], 6.8, atol=0.1)
