"""The reproduction of the paper: its report at a tiny budget (default run), and the full
run's goals behind the ``slow`` marker (``python -m pytest -m slow``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import paper


def test_paper_report_at_a_tiny_budget(tmp_path):
    results = paper.run(tmp_path, n_eval=12, games=22, progress=False)
    for name in ("report.md", "results.json", "trajectories.png", "surface_facl.png", "facl.npz"):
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
    r = paper.run(tmp_path, progress=False)
    ev = r["evaluation"]
    assert ev["Table 3 (untrained facl)"]["test_start"]["outcome"] != "captured"
    assert ev["facl (learned)"]["test_start"]["outcome"] == "captured"
    assert (
        ev["facl (learned)"]["capture_rate"] > ev["Table 3 (untrained facl)"]["capture_rate"] + 0.2
    )
    improved = ev["facl_improved (learned)"]
    assert improved["test_start"]["outcome"] == "captured"
    assert improved["test_start"]["distance_to_optimal_point"] <= 5.0
    assert improved["capture_rate"] >= 0.95 and improved["mean_time_ratio"] <= 1.03
    assert ev["pn"]["capture_rate"] >= 0.97 and ev["optimal"]["capture_rate"] == 1.0
    assert np.isclose(r["test_start_optimal"]["time"], 6.8, atol=0.1)
