"""Reductions of collected cells (the tiny fake store of conftest.py): per task over seeds, per
column over tasks, score matrices, sweeps and curves, each checked against the run records."""

import numpy as np
import pandas as pd
import pytest

from mp1bench.records import protocols
from mp1bench.report import aggregate as agg
from mp1bench.report.collect import collect


@pytest.fixture(scope="module")
def cells(store):
    exp, results, _ = store
    df = collect(str(exp), results)
    return df, agg.per_task(df)


def test_per_task_is_the_seed_mean_and_std_of_the_runs(cells):
    df, tasks = cells
    runs = df[(df.group == "main") & (df.method == "mp1") & (df.task == "door-open")]
    row = tasks[(tasks.group == "main") & (tasks.method == "mp1") & (tasks.task == "door-open")]
    (row,) = row.to_dict("records")
    want = 100 * runs.top5.astype(float)
    assert row["mean"] == pytest.approx(want.mean())
    assert row["std"] == pytest.approx(want.std(ddof=protocols.DEFAULT_DDOF))
    assert (row["n_done"], row["n_seeds"]) == (2, 2)
    k = sum(sum(map(bool, e[-1])) for e in runs.episodes)
    assert (row["final_k"], row["final_n"]) == (k, 8)  # 4 episodes x 2 seeds, final eval
    assert row["wilson_lo"] <= 100 * k / 8 <= row["wilson_hi"]


def test_a_missing_seed_is_counted_not_dropped(cells):
    _, tasks = cells
    (row,) = tasks[(tasks.group == "main") & (tasks.method == "dp3")
                   & (tasks.task == "button-press")].to_dict("records")  # fmt: skip
    assert (row["n_done"], row["n_seeds"]) == (1, 2) and row["detail"] == "not run"
    (pen,) = tasks[(tasks.variant == "on") & (tasks.task == "adroit-pen")].to_dict("records")
    assert pen["n_done"] == 0 and np.isnan(pen["mean"])


def test_columns_reduce_over_their_tasks_with_the_counts_they_have(cells):
    _, tasks = cells
    main = tasks[(tasks.group == "main") & (tasks.method == "mp1")]
    red = agg.reduce_columns({"all": main, "none": main.iloc[:0]})
    assert red["all"]["mean"] == pytest.approx(main["mean"].mean())
    assert (red["all"]["done"], red["all"]["total"], red["all"]["seeds"]) == (2, 2, 2)
    assert red["none"]["done"] == 0 and np.isnan(red["none"]["mean"])


def test_score_matrix_and_main_rows(cells):
    df, _ = cells
    main = agg.main_rows(df)
    assert set(main.group) >= {"main"} and not main.runtime.map(bool).any()
    assert set(main.variant) == {"default"}
    mat = agg.score_matrix(main[(main.method == "dp3") & (main.group == "main")])
    assert mat.shape == (2, 2) and np.isnan(mat).sum() == 1  # the seed never run


def test_sweeps_and_curves_follow_the_cells(cells):
    df, tasks = cells
    nfe = agg.sweep(tasks[tasks.group == "nfe"], lambda r: r["runtime"].get("nfe"))
    assert list(nfe.x) == [1.0, 2.0] and set(nfe.tasks) == {2}
    want = tasks[(tasks.group == "nfe") & (tasks.variant == "nfe=1")]["mean"].mean()
    assert nfe.iloc[0]["mean"] == pytest.approx(want)
    cur = agg.curves(df[df.group == "main"])
    one = cur[(cur.method == "mp1") & (cur.task == "door-open")]
    assert list(one.epoch) == [0, 1, 2] and set(one.n) == {2}


def test_a_sweep_point_averages_only_the_tasks_done_at_every_x():
    """A point over more tasks than its neighbours would move for the tasks, not for x."""
    rows = [("a", 0, 10.0), ("b", 0, 30.0), ("a", 1, 20.0), ("b", 1, 40.0), ("c", 1, 99.0)]
    tasks = pd.DataFrame(
        [
            {
                "method": "mp1",
                "task": t,
                "x": x,
                "mean": m,
                "std": np.nan,
                "n_done": 1,
                "infer_ms": np.nan,
            }
            for t, x, m in rows
        ]  # fmt: skip
    )
    pts = agg.sweep(tasks, lambda r: r["x"])
    assert list(pts.x) == [0.0, 1.0] and set(pts.tasks) == {2}
    assert list(pts["mean"]) == pytest.approx([20.0, 30.0])  # task c (only at x=1) left out


def test_provenance_says_what_made_the_cells(cells):
    df, _ = cells
    prov = agg.provenance(df)
    assert prov["profiles"] == ["smoke"] and prov["epochs"] == [2] and prov["episodes"] == [4]
    runs = df.drop_duplicates("run_id")  # a run behind several cells (a shared default) once
    assert len(runs) < len(df) and runs.run_id.notna().all()
    assert prov["seeds"] == [0, 1] and prov["done"] == int((runs.state == "done").sum())
    assert prov["total"] == len(runs) > prov["done"]
    twice = pd.concat([df, df.assign(variant="nfe10")])  # a variant's cells: the same runs
    assert (agg.provenance(twice)["done"], agg.provenance(twice)["total"]) == (
        prov["done"],
        prov["total"],
    )
