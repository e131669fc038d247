"""The declared figures: each draws from the tiny fake store (conftest.py), says why when its
data is absent, and names the groups it needs."""

import pytest

from mp1bench.report import aggregate as agg
from mp1bench.report import figure_defs as fd
from mp1bench.report.collect import collect


@pytest.fixture(scope="module")
def cells(store):
    exp, results, _ = store
    df = collect(str(exp), results)
    return df, agg.per_task(df)


def test_every_figure_draws_from_the_cells(cells, tmp_path):
    df, tasks = cells
    for name, draw in fd.FIGURES.items():
        assert draw(df, tasks, tmp_path) == tmp_path / f"{name}.png", name


def test_a_figure_without_its_data_says_why(cells, tmp_path):
    df, tasks = cells
    none, no_tasks = df.iloc[:0], tasks.iloc[:0]
    for name, draw in fd.FIGURES.items():
        reason = draw(none, no_tasks, tmp_path)
        assert isinstance(reason, str) and reason.startswith("no data ("), name
    assert not list(tmp_path.iterdir())


def test_figure_groups_name_groups_the_figures_draw():
    assert set(fd.FIGURE_GROUPS) <= set(fd.FIGURES)
    assert fd.FIGURE_GROUPS["success_vs_demos"] == ("demos",)
