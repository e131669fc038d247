"""The paper's transcribed numbers (paper_data/paper.csv) against its LaTeX source: each
average recomputes from its cells, cells read as printed, row labels of the flow ratio."""

import re
from pathlib import Path

import pytest

from mp1bench.errors import UserError
from mp1bench.report import paper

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


def test_flow_ratio_labels_and_missing_cells():
    assert paper.flow_ratio_label(0.0) == "0 (r = t)" and paper.flow_ratio_label(0.5) == "0.50"
    assert paper.flow_ratio_label(0.3) is None
    assert paper.paper_value("table1", "mp1", "no-such-column") is None
    assert paper.paper_text("dispersive", "MP1", "no-such-task") is None
    assert "swapped" in paper.paper_note("dispersive", "MP1", "adroit-door")
    assert paper.paper_note("table1", "mp1", "no-such-column") == ""


def test_a_missing_paper_file_is_one_clear_error(tmp_path):
    with pytest.raises(UserError, match="numbers .* are missing"):
        paper.load_paper(str(tmp_path / "absent.csv"))
