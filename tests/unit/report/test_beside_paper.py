"""The report summary's ranking of the methods."""

import pandas as pd

from mp1bench.report.beside_paper import _order_items


def test_methods_are_ranked_over_the_tasks_every_method_has():
    main = pd.DataFrame(
        [
            ("mp1", "door-open", 90.0),
            ("mp1", "reach", 10.0),  # only MP1 has reach: left out of the comparison
            ("dp3", "door-open", 80.0),
            ("dp3", "button-press", 50.0),  # only DP3 has button-press
        ],
        columns=["method", "task", "mean"],
    ).assign(n_done=1)
    first = _order_items(main)[0]
    # over all of each method's tasks DP3 (65) would lead MP1 (50); on door-open MP1 leads
    assert "over the 1 tasks every method has" in first
    assert first.index("MP1 90.0") < first.index("DP3 80.0")
    assert "2 tasks that not every method has yet are left out" in first
    none_shared = main[main.task != "door-open"]
    assert _order_items(none_shared)[0].startswith("No task has a number for every method")


def test_no_rank_correlation_is_given_over_fewer_than_five_points():
    from mp1bench.report.beside_paper import ours_vs_paper

    def main(tasks):
        rows = [(m, t, "easy", 50.0 + i) for i, m in enumerate(["mp1", "dp3"]) for t in tasks]
        frame = pd.DataFrame(rows, columns=["method", "task", "difficulty", "mean"])
        return frame.assign(n_done=1)

    points, corr = ours_vs_paper(main(["door-open", "button-press"]))
    assert len(points) == 2 and "ours_vs_paper_rho" not in corr  # one group, two methods
    assert "difficulty_rho" not in corr


def test_a_group_row_says_how_many_of_its_tasks_are_done():
    from mp1bench.report.beside_paper import ours_vs_paper
    from mp1bench.report.plots import _row_label

    rows = [
        ("mp1", "door-open", "easy", 90.0, 1),
        ("mp1", "button-press", "easy", None, 0),  # not run yet
        ("dp3", "door-open", "easy", 80.0, 1),
        ("dp3", "button-press", "easy", 70.0, 1),
    ]
    frame = pd.DataFrame(rows, columns=["method", "task", "difficulty", "mean", "n_done"])
    points, _ = ours_vs_paper(frame)
    easy = points[points.column == "easy"].set_index("method")
    assert easy.loc["MP1", "ours"] == 90.0 and easy.loc["MP1", ["tasks", "of"]].tolist() == [1, 2]
    assert easy.loc["DP3", "ours"] == 75.0 and easy.loc["DP3", ["tasks", "of"]].tolist() == [2, 2]
    assert _row_label(points, "easy") == "easy\n(1-2 of 2 tasks)"
    full = frame.assign(mean=frame["mean"].fillna(60.0), n_done=1)
    assert _row_label(ours_vs_paper(full)[0], "easy") == "easy"  # all done: the bare name


def test_the_headline_keeps_a_finished_methods_own_mean_while_others_catch_up():
    from mp1bench.report.beside_paper import headline_table

    main = pd.DataFrame(
        [
            ("mp1", "door-open", 90.0),
            ("mp1", "reach", 10.0),
            ("dp3", "door-open", 80.0),
            ("dp3", "reach", 40.0),
            ("flowpolicy", "door-open", 70.0),  # FlowPolicy has only door-open so far
        ],
        columns=["method", "task", "mean"],
    ).assign(n_done=1)
    head = headline_table(main).set_index("Method")
    assert head["ours: mean over the 1 tasks every method has (%)"].tolist() == [
        "90.0",
        "80.0",
        "70.0",
    ]
    assert head.loc["DP3", "ours: mean over the tasks it has (%)"] == "60.0"
    assert head.loc["MP1", "ours: mean over the tasks it has (%)"] == "50.0"
    assert head["its tasks"].tolist() == [2, 2, 1]
    even = headline_table(main[main.method != "flowpolicy"])  # every method on every task
    assert list(even.columns) == [
        "Method",
        "ours: mean over 2 tasks (%)",
        "paper: 37-task average (%)",
    ]
    assert even["ours: mean over 2 tasks (%)"].tolist() == ["60.0", "50.0"]
