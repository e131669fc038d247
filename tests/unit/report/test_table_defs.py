"""The declared tables laid out from the tiny fake store (conftest.py): Table 1 with the paper
in every cell, the ablation layouts, the flow ratio under both readings, per-task rows."""

import pytest

from mp1bench.report import aggregate as agg
from mp1bench.report import table_defs as td
from mp1bench.report.collect import collect


@pytest.fixture(scope="module")
def cells(store):
    exp, results, _ = store
    df = collect(str(exp), results)
    df.attrs["reference"] = "mp1"
    return df, agg.per_task(df)


def test_every_declared_table_builds_from_the_cells(cells):
    df, tasks = cells
    names = [t.name for t in td.TABLES]
    assert len(set(names)) == len(names)
    for t in td.TABLES:
        assert len(t.build(df, tasks)), t.name
        assert len(t.provenance_cells(df)) <= len(df)


def test_table1_marks_methods_outside_the_harness_and_keeps_the_paper(cells):
    _, tasks = cells
    t1 = td.table1(td.main_tasks(tasks), "mean", "std", "table1").set_index("Method")
    assert t1.loc["DP", "Adroit Hammer"] == "not in harness (paper 16±10)"
    assert t1.loc["MP1", "NFE"] == "1 (paper 1)"
    assert t1.loc["MP1", "Adroit Hammer"] == "— missing (paper 100±0)"


def test_an_ablation_has_a_row_per_variant_and_a_column_per_task(cells):
    df, tasks = cells
    disp = td.TABLES[[t.name for t in td.TABLES].index("dispersive")].build(df, tasks)
    assert list(disp.Variant) == ["on (MP1)", "off (-Loss_dis)"]
    assert list(disp.columns) == ["Variant", "adroit-pen", "door-open", "Average"]
    assert disp.iloc[0]["adroit-pen"] == "— missing (paper 69±2 †)"


def test_the_flow_ratio_share_is_read_from_the_overrides(cells):
    _, tasks = cells
    assert td._share(tasks, "share_r_eq_t=1") == 1.0
    assert td._share(tasks, "share_r_eq_t=0.75") == 0.75  # not run here: from its name
    text = td._flow_text(tasks, "share_r_eq_t=0", "average")
    assert text == " (paper, ratio=share: 72.6±3.0; ratio=1-share: 2.4±1.0)"


def test_per_task_rows_count_seeds_and_say_what_is_missing(cells):
    df, tasks = cells
    rows = td.per_task_table(df, tasks)
    dp3 = rows[(rows.Group == "main") & (rows.Method == "DP3") & (rows.Task == "button-press")]
    assert dp3.iloc[0]["Seeds"] == "1/2" and dp3.iloc[0]["Note"] == "not run"
    pen = rows[rows.Task == "adroit-pen"].iloc[0]
    assert pen["Top-5 success %"] == "— missing" and pen["Wilson 95% %"] == "—"
