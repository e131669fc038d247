"""collect reads an experiment's grid cells from the store: one row per cell, a run not done
kept as missing (never dropped), tasks of a suite that is not installed marked as such."""

from mp1bench.report.collect import collect


def test_collect_keeps_missing_cells(store):
    exp, results, _ = store
    df = collect(str(exp), results)
    miss = df[(df.method == "dp3") & (df.task == "button-press") & (df.seed == 1)]
    assert list(miss.state) == ["missing"] and miss.iloc[0].detail == "not run"
    pen = df[df.task == "adroit-pen"]
    assert len(pen) == 2 and set(pen.state) == {"missing"}  # not run: on and off
    assert set(pen.detail) == {"not run"}
    done = df[(df.group == "main") & (df.state == "done")]
    assert len(done) == 7 and all(len(r) == 3 for r in done.success_rates)
    assert set(df[df.group == "nfe"].state) == {"done"}


def test_collect_marks_tasks_of_uninstalled_suites(tmp_path):
    exp = tmp_path / "other.toml"
    exp.write_text(
        'profile = "smoke"\n[[grid]]\nmethods = ["mp1"]\ntasks = ["door-open", "other-suite-task"]'
        "\nseeds = [0]\n"
    )
    df = collect(str(exp), tmp_path / "results")
    other = df[df.task == "other-suite-task"]
    assert list(other.state) == ["missing"] and list(other.detail) == ["task not installed"]
