"""The default roots are the project's: found from any folder inside the checkout (as git finds
its repository), overridden by an explicit root or the environment."""

from pathlib import Path

from mp1bench import project
from mp1bench.data.demos import data_root
from mp1bench.records.layout import results_root

CHECKOUT = Path(__file__).resolve().parents[2]


def test_a_subfolder_of_the_project_finds_the_projects_results(monkeypatch):
    monkeypatch.delenv("MP1BENCH_RESULTS", raising=False)
    monkeypatch.delenv("MP1BENCH_DATA", raising=False)
    monkeypatch.chdir(CHECKOUT / "docs")
    assert results_root() == CHECKOUT / "results"
    assert data_root() == CHECKOUT / "data"


def test_another_project_folder_is_found_from_inside_it(tmp_path, monkeypatch):
    monkeypatch.delenv("MP1BENCH_RESULTS", raising=False)
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "mp1bench"\n')
    (tmp_path / "deep" / "er").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "deep" / "er")
    assert results_root() == tmp_path / "results"


def test_an_explicit_root_wins_then_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("MP1BENCH_RESULTS", str(tmp_path / "env"))
    assert results_root(tmp_path / "mine") == tmp_path / "mine"
    assert results_root() == tmp_path / "env"
    assert project.default_root("x", "MP1BENCH_UNSET_FOR_TEST") == CHECKOUT / "x"
