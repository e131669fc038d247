"""The scaling report and `status` show a run that is part-way (stopped, or still training) as
far as its evaluations go, marked as such, beside finished runs; the report is built aside
and moved into place whole."""

from __future__ import annotations

import re

import pytest

from mp1bench.cli import main
from mp1bench.grid import load_experiment
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import run_lock
from mp1bench.report import build_report
from mp1bench.report.scaling import (
    budget_table,
    curves,
    eval_points,
    headline_table,
    reach_table,
    summary_paragraphs,
    training_clock,
)
from mp1bench.report.scaling.declared import Declared
from mp1bench.train import Trainer
from mp1bench.train.trainer import Preempted

EARLY = Declared.of(load_experiment("scaling")).early  # the built-in experiment's: cpu, 1,008


def summary(points, reference: str, other: str) -> list[str]:
    return summary_paragraphs(points, reference, other, EARLY)


EXPERIMENT = """
profile = "{profile}"
reference = "hand_mlp"
report = "scaling"
[[grid]]
name = "curves"
methods = ["hand_mlp", "fake_mlp"]
tasks = ["fake-reach"]
seeds = [0]
overrides = {{ eval_epochs = [0, 1, 3] }}

[analysis]
budgets = [1000, 2000]
early = {{ profile = "cpu", steps = 1008 }}
"""


@pytest.fixture
def experiment(plugin_entry_points, tmp_path, monkeypatch, fake_profile):
    plugin_entry_points("mp1bench.policies", "fake_mlp", "mp1bench_fake:FakeMLPPolicy")
    plugin_entry_points("mp1bench.policies", "hand_mlp", "mp1bench_fake.hand:HandMLP")
    plugin_entry_points("mp1bench.tasks", "fake", "mp1bench_fake:SUITE")
    prof = fake_profile(epochs=4, eval_every=2)
    exp = tmp_path / "scal.toml"
    exp.write_text(EXPERIMENT.format(profile=prof))
    root, data = tmp_path / "results", tmp_path / "data"
    over = ["eval_epochs=[0,1,3]"]
    done = resolve("hand_mlp", "fake-reach", 0, str(prof), over)[0]
    Trainer(done, root, data, progress=False)()
    part = resolve("fake_mlp", "fake-reach", 0, str(prof), over)[0]
    save = RunDir.save_checkpoint

    def stop_after_epoch_1(self, state):
        save(self, state)
        if state["epoch"] == 1:
            raise Preempted("stopped after epoch 1")

    with monkeypatch.context() as m, pytest.raises(Preempted):
        m.setattr(RunDir, "save_checkpoint", stop_after_epoch_1)
        Trainer(part, root, data, progress=False)()
    return exp, root, done.run_id, part.run_id


def test_a_part_way_run_is_drawn_as_far_as_it_goes(experiment, plugin_entry_points, capsys):
    exp, root, done, part = experiment
    points = eval_points(str(exp), root)
    by_run = {r: g for r, g in points.groupby("run_id")}
    assert list(by_run[done].epoch) == [0.0, 1.0, 3.0, 4.0] and set(by_run[done].state) == {"done"}
    assert list(by_run[part].epoch) == [0.0, 1.0] and set(by_run[part].state) == {"part-way"}
    assert (by_run[part].expected == 4).all() and (by_run[part].evaluated == 2).all()
    cur = curves(points)
    assert (
        cur[cur.method == "fake_mlp"].partial.all()
        and not cur[cur.method == "hand_mlp"].partial.any()
    )
    assert ((cur.lo <= cur["mean"]) & (cur["mean"] <= cur.hi)).all()  # Wilson band holds the mean
    reach = reach_table(points, "hand_mlp", ["fake_mlp"])
    assert reach["last common step"].iloc[0] == int(by_run[part].step.max())
    table = budget_table(points, ["hand_mlp", "fake_mlp"], budgets=(int(by_run[part].step.max()),))
    assert table.iloc[:, -1].tolist()[1].endswith("*")  # fake_mlp's value is a part-way one
    # status says how far the part-way run has got
    assert main(["status", str(exp), "--results", str(root)]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"{part} partial epoch \d+/4, evaluations 2/4, last at step", out), out
    with run_lock(RunDir.of(part, root).weights):  # as while a worker trains it
        assert main(["sweep", str(exp), "--results", str(root), "--dry-run"]) == 0
    assert "1 runs training now (not in the estimate)" in capsys.readouterr().out
    # the report draws both and says which is part-way
    report = build_report(str(exp), root, root / "rep")
    text = report.read_text()
    assert "1 finished, 1 part-way" in text and "(root / 'rep' / 'figures')" not in text
    assert (points.train_cpu_s > 0).all() and "the CPU time of the runs' training" in text
    assert (root / "rep" / "figures" / "curves_steps.png").exists()
    assert not (root / ".rep.building").exists()


def test_the_summary_calls_runs_under_way_only_those_with_evaluations():
    import pandas as pd

    rows = [  # two finished runs on one task, and a pending run with no evaluation
        {"group": "curves", "method": m, "task": "assembly", "seed": 0, "state": "done",
         "epoch": e, "step": 63.0 * (e + 1), "success_rate": r, "k": 20 * r, "n": 20}
        for m, rates in (("mp1", (0.4, 0.9)), ("dp3", (0.85, 0.9)))
        for e, r in zip((15, 239), rates)
    ] + [{"group": "curves", "method": "mp1", "task": "push", "seed": 0, "state": "pending",
          "epoch": float("nan"), "step": float("nan"), "success_rate": float("nan"),
          "k": float("nan"), "n": float("nan")}]  # fmt: skip
    points = pd.DataFrame(rows)
    (text,) = summary(points, "mp1", "dp3")
    assert "caught up" in text and "still under way" not in text
    # MP1 behind at the cpu budget and level at the end: the order is the budget's
    assert "On this task the cpu Table 1's gap is one of budget" in text
    assert "It first reached DP3 by 15,120 steps (15x the cpu budget)" in text
    assert "stays at or above it from 15,120 steps (15x) on every task" in text
    blip = [  # MP1 level with DP3 once at step 252 (one noisy evaluation), behind, then level
        {"group": "curves", "method": m, "task": "assembly", "seed": 0, "state": "done",
         "epoch": e, "step": 63.0 * (e + 1), "success_rate": r, "k": 20 * r, "n": 20}
        for m, rates in (("mp1", (0.3, 0.4, 0.9)), ("dp3", (0.3, 0.85, 0.9)))
        for e, r in zip((3, 15, 239), rates)
    ]  # fmt: skip
    (text,) = summary(pd.DataFrame(blip), "mp1", "dp3")
    assert "first reached DP3 by 252 steps" in text and "from 15,120 steps (15x)" in text
    level = points.assign(success_rate=lambda d: d.success_rate.where(d.epoch != 15, 0.9))
    assert "gap is one of budget" not in summary(level, "mp1", "dp3")[0]  # no gap at 1k
    partial = points.assign(state=lambda d: d.state.where(d.method != "dp3", "partial"))
    assert "still under way" in summary(partial, "mp1", "dp3")[0]


def test_a_later_group_gets_its_own_answer_line():
    """The headline answers from the first group; Adroit, where MP1 never learns and DP3 does,
    gets its own line rather than vanishing from the answer or diluting the first's."""
    import pandas as pd

    def run(group, task, method, rates, state="done"):
        return [{"group": group, "method": method, "task": task, "seed": 0, "state": state,
                 "epoch": e, "step": 63.0 * (e + 1), "success_rate": r, "k": 20 * r, "n": 20}
                for e, r in zip((15, 239), rates)]  # fmt: skip

    rows = run("curves", "assembly", "mp1", (0.4, 0.9)) + run("curves", "assembly", "dp3",
                                                              (0.85, 0.9))  # fmt: skip
    alone = summary(pd.DataFrame(rows), "mp1", "dp3")
    rows += run("adroit", "adroit-hammer", "mp1", (0.0, 0.0), "partial")
    rows += run("adroit", "adroit-hammer", "dp3", (0.1, 0.5))
    rows += run("adroit", "adroit-door", "dp3", (0.0, 0.0))  # MP1 has no run there yet
    lines = summary(pd.DataFrame(rows), "mp1", "dp3")
    assert lines[0] == alone[0]  # the first group's answer is its own
    adroit = lines[1]
    assert adroit.startswith(
        "**The adroit tasks** (adroit-hammer; adroit-door: DP3 only; runs still under way):"
    )
    assert "MP1 averages 0.0% against DP3's 50.0% and is at or above it on 0 of 1 task." in adroit
    assert "On this one task so far: the gap does not narrow (-50.0 points at the end)" in adroit
    rows += run("adroit", "adroit-door", "mp1", (0.0, 0.0))  # a tie at 0% is named as one
    adroit = summary(pd.DataFrame(rows), "mp1", "dp3")[1]
    assert "is at or above it on 1 of 2 tasks (both at 0% on adroit-door)." in adroit


def test_the_time_figure_falls_back_to_wall_time_when_a_record_lacks_cpu_time():
    import pandas as pd

    cpu = pd.DataFrame({"step": [63.0, 126.0], "train_s": [9.0, 20.0], "train_cpu_s": [8.0, 16.0]})
    assert training_clock(cpu)[0] == "train_cpu_s"
    old = cpu.assign(train_cpu_s=[8.0, float("nan")])  # one run's records predate the field
    column, _, line = training_clock(old)
    assert column == "train_s" and "wall time less their evaluations" in line


def test_the_headline_compares_the_methods_on_the_tasks_both_have_reached():
    import pandas as pd

    rows = [  # dp3 has finished assembly and push; mp1 only assembly
        {"group": "curves", "method": m, "task": t, "seed": 0, "state": "done", "epoch": 15,
         "step": 1008.0, "success_rate": r, "k": 20 * r, "n": 20}
        for m, t, r in (("mp1", "assembly", 0.4), ("dp3", "assembly", 0.8), ("dp3", "push", 0.2))
    ]  # fmt: skip
    head = headline_table(pd.DataFrame(rows), ["mp1", "dp3"], budgets=(1000, 2000))
    assert head["~1k steps"].tolist() == ["40.0 (1 of 2 tasks)", "80.0 (1 of 2 tasks)"]
    assert head["~2k steps"].tolist() == ["—", "—"]


def test_a_scaling_report_says_in_one_line_what_its_experiment_file_lacks():
    from mp1bench.errors import UserError

    with pytest.raises(UserError, match=r"\[analysis\] names no budgets, early"):
        Declared.of({"name": "e"})
    with pytest.raises(UserError, match=r"unknown key\(s\) budget$"):
        Declared.of({"name": "e", "analysis": {"budget": [1]}})
    built_in = Declared.of(load_experiment("scaling"))
    assert built_in.budgets[0] == 1000 and built_in.early.steps == 1008
