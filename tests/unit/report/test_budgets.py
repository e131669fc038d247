"""The longer-budget report's sections: top-5 beside the final weights on held-out episodes,
each method at two budgets beside the paper, the cells done per suite, and the size of top-5's
optimism at a constant true rate."""

import pandas as pd
import pytest

from mp1bench.report.budgets import budget_table, held_out_table, tier_table, top5_optimism


def cells(rows):
    """Main-grid cells (method, task, suite, top5, held_out) as collect() gives them."""
    base = {"group": "main", "variant": "default", "runtime": {}, "seed": 0, "state": "done"}
    return pd.DataFrame([{**base, **r} for r in rows])


def test_top5_reads_above_a_constant_rate_by_chance_and_not_at_the_ends():
    assert top5_optimism(0.5, 20, 6) == pytest.approx(0.528, abs=0.003)  # best 5 of 6
    assert top5_optimism(0.5, 10, 6) > top5_optimism(0.5, 20, 6)  # fewer episodes: more
    assert top5_optimism(1.0, 20, 6) == 1.0 and top5_optimism(0.0, 20, 6) == 0.0
    assert top5_optimism(0.5, 20, 5) == pytest.approx(0.5, abs=0.002)  # nothing dropped


def test_the_final_weights_table_pairs_each_task_and_splits_the_difference():
    """final − top-5 is paired per task; held-out − last periodic compares the same final
    weights on two samples of episodes (the part of the gap that is sampling alone)."""
    row = {"suite": "metaworld"}
    df = cells(
        [
            {**row, "method": "mp1", "task": "a", "top5": 0.6, "final": 0.7, "held_out": 0.5},
            {**row, "method": "mp1", "task": "b", "top5": 0.8, "final": 0.6, "held_out": 0.6},
            {**row, "method": "mp1", "task": "c", "top5": 0.4, "final": 0.4, "held_out": None},
            {**row, "method": "dp3", "task": "a", "top5": 0.5, "final": 0.45, "held_out": 0.5},
        ]
    )
    table = held_out_table(df).set_index("Method")
    assert table.loc["MP1", "tasks"] == 2  # task c has no held-out number: left out
    assert table.loc["MP1", "top-5 of periodic evaluations (%)"] == "70.0"
    assert table.loc["MP1", "final weights, last periodic evaluation (%)"] == "65.0"
    assert table.loc["MP1", "final weights, held-out episodes (%)"] == "55.0"
    assert table.loc["MP1", "final − top-5 (points)"].startswith("-15.0 [")
    # per task -20 and 0: mean -10, t(0.975, 1) * std 14.14 / sqrt 2 = 127.06
    assert table.loc["MP1", "held-out − last periodic (points)"] == "-10.0 [-137.1, +117.1]"
    assert table.loc["DP3", "final − top-5 (points)"] == "+0.0"  # one task: no interval
    assert table.loc["DP3", "held-out − last periodic (points)"] == "+5.0"


def test_budgets_compare_each_method_over_the_tasks_it_has_at_both():
    here = cells(
        [
            {"method": "mp1", "task": "a", "suite": "metaworld", "top5": 0.9},
            {"method": "mp1", "task": "b", "suite": "metaworld", "top5": 0.7},
            {"method": "dp3", "task": "a", "suite": "metaworld", "top5": 0.8},
        ]
    )
    there = cells(
        [
            {"method": "mp1", "task": "a", "suite": "metaworld", "top5": 0.3},
            {"method": "dp3", "task": "a", "suite": "metaworld", "top5": 0.6},
            {"method": "dp3", "task": "b", "suite": "metaworld", "top5": 0.1},
        ]
    )
    table = budget_table(here, there, ("cpu-long", "cpu")).set_index("Method")
    assert table.loc["MP1", "tasks"] == 1 and table.loc["MP1", "gain (points)"] == 60.0
    assert table.loc["DP3", "cpu (%)"] == 60.0 and table.loc["DP3", "cpu-long (%)"] == 80.0
    assert table.loc["MP1", "paper: 37-task average (%)"] == 78.9
    assert list(table.index) == ["MP1", "DP3"]  # by this budget's mean


def test_the_tier_table_counts_done_cells_per_suite():
    df = cells(
        [
            {"method": "mp1", "task": "a", "suite": "metaworld", "top5": 0.9},
            {"method": "mp1", "task": "b", "suite": "metaworld", "state": "missing"},
            {"method": "mp1", "task": "h", "suite": "adroit", "state": "missing"},
        ]
    )
    row = tier_table(df).set_index("Method").loc["MP1"]
    assert row["metaworld"] == "1 / 2" and row["adroit"] == "0 / 1"
