"""Statistics and the paper's transcribed numbers, on hand-made evaluations (the per-run
protocols are tests/unit/records/test_protocols.py)."""

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from mp1bench.report import paper, stats

# the table environments of the paper's LaTeX source (the seed), kept with the tests
SEED = Path(__file__).resolve().parents[2] / "fixtures" / "paper_tables.tex"
WEIGHTS = {
    "adroit-hammer": 1,
    "adroit-door": 1,
    "adroit-pen": 1,
    "easy": 21,
    "medium": 4,
    "hard": 4,
    "very_hard": 5,
}


def test_iqm_and_bootstrap():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)
    assert stats.iqm([[1, 2, 3, 4], [5, 6, 7, 8]]) == pytest.approx(4.5)
    scores = np.array([[0.1, 0.2, 0.3], [0.5, 0.6, np.nan], [0.9, 1.0, 0.8]])
    point, lo, hi = stats.stratified_bootstrap_ci(scores, reps=500, seed=0)
    assert lo <= point <= hi
    assert stats.stratified_bootstrap_ci(scores, reps=500, seed=0) == (point, lo, hi)
    const = stats.stratified_bootstrap_ci(np.full((2, 3), 0.4), stats.mean_score, reps=50)
    assert const == pytest.approx((0.4, 0.4, 0.4))


def test_probability_of_improvement():
    x = np.array([[0.2, 0.4, 0.6], [0.1, 0.5, 0.9]])
    point, lo, hi = stats.probability_of_improvement(x, x, reps=200)
    assert point == pytest.approx(0.5)
    assert lo <= 0.5 <= hi
    assert stats.probability_of_improvement(x + 1, x, reps=50)[:3] == (1.0, 1.0, 1.0)
    # task 1: x beats y in 3 of 4 pairs; task 2: ties everywhere -> (0.75 + 0.5) / 2
    p = stats.probability_of_improvement([[1, 3], [2, 2]], [[0, 2], [2, 2]], reps=10)[0]
    assert p == pytest.approx(0.625)


def test_wilson():
    lo, hi = stats.wilson_interval(10, 20)
    assert (round(lo, 3), round(hi, 3)) == (0.299, 0.701)
    lo, hi = stats.wilson_interval(20, 20)
    assert hi == 1.0 and round(lo, 3) == 0.839
    assert all(math.isnan(v) for v in stats.wilson_interval(0, 0))


def test_paper_average_recomputes_from_cells():
    for method in ("mp1", "dp", "adaflow", "dp3", "simple_dp3", "flowpolicy", "cp"):
        cells = {c: paper.paper_value("table1", method, c) for c in WEIGHTS}
        mean = sum(cells[c][0] * n for c, n in WEIGHTS.items()) / 37
        std = sum(cells[c][1] * n for c, n in WEIGHTS.items()) / 37
        avg = paper.paper_value("table1", method, "average")
        assert mean == pytest.approx(avg[0], abs=0.15)  # CP: 49.98 printed 50.1
        assert std == pytest.approx(avg[1], abs=0.1)
    cells = {c: paper.paper_value("table1", "mp1", c) for c in WEIGHTS}
    assert round(sum(cells[c][0] * n for c, n in WEIGHTS.items()) / 37, 1) == 78.9
    assert round(sum(cells[c][1] * n for c, n in WEIGHTS.items()) / 37, 1) == 2.1


def test_paper_cells_match_the_seed_text():
    text = SEED.read_text()
    assert re.search(r"MP1\s*&\s*-\s*&1\s*&\s*\\textbf\{100\}\$\\pm\$0 & \\textbf\{69\}", text)
    assert "FlowPolicy & AAAI'25  & 1  &98$\\pm${1} &61$\\pm${2}& 54$\\pm${4}" in text
    assert paper.paper_text("table1", "flowpolicy", "adroit-door") == "61±2"
    assert "5.25$\\pm${2.5}" in text and paper.paper_text("table1", "dp", "hard") == "5.25±2.5"
    assert (
        "72.6$\\pm$3.0" in text
        and paper.paper_text("flow_ratio", "0 (r = t)", "average") == "72.6±3.0"
    )
    assert "6.8}$\\pm${0.1}" in text
    assert paper.paper_text("inference", "mp1", "average") == "6.8±0.1"
    assert (
        "50.7$\\pm$7.6" in text
        and paper.paper_text("dispersive", "-Loss_dis", "push") == "50.7±7.6"
    )
    flow = paper.load_paper().query("table == 'flow_ratio'")
    assert set(flow.method) == {"0 (r = t)", "0.25", "0.50", "0.75", "1.0"}
    assert flow.note.str.contains("share_r_equals_t = 1 - 0 = 1").any()


def test_task_bootstrap_interval_with_one_seed_per_task():
    from mp1bench.report.stats import task_bootstrap_ci, task_bootstrap_poi

    scores = np.array([[0.1], [0.5], [0.9], [0.3]])
    point, lo, hi = task_bootstrap_ci(scores, seed=0)
    assert point == pytest.approx(float(sps.trim_mean(scores.ravel(), 0.25)))
    assert lo < point < hi  # tasks differ: resampling them gives an interval
    assert task_bootstrap_ci(scores, seed=0) == (point, lo, hi)  # seeded
    p, plo, phi = task_bootstrap_poi(scores, scores * 0 + 0.4)
    assert p == pytest.approx(0.5) and 0.0 <= plo <= p <= phi <= 1.0
