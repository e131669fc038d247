"""The ablations report on fake records: only its own tables and figures, paired differences
that equal the records' numbers, verdicts that follow the interval, and one line for a
comparison without runs."""

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from mp1bench.grid import load_experiment
from mp1bench.report import build_report
from mp1bench.report.ablations import Comparison, compare, flow_reading
from mp1bench.report.collect import collect
from mp1bench.report.paper import claim

TASKS = '["door-open", "button-press", "drawer-close", "reach", "push"]'
# the built-in ablations' comparisons, as mp1bench/experiments/ablations.toml declares them
COMPARISONS = "".join(
    "\n[[analysis.comparisons]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in c.items())
    for c in load_experiment("ablations")["analysis"]["comparisons"]
)
EXPERIMENT = f"""
profile = "smoke"
reference = "mp1"
report = "ablations"

[[grid]]
name = "dispersive"
methods = ["mp1"]
tasks = {TASKS}
seeds = [0]
variants = [{{ name = "on" }}, {{ name = "off", overrides = {{ dispersive = false }} }}]

[[grid]]
name = "flow_ratio"
methods = ["mp1"]
tasks = ["door-open", "reach"]
seeds = [0]
variants = [{{ name = "share_r_eq_t=0", overrides = {{ share_r_equals_t = 0.0 }} }},
            {{ name = "share_r_eq_t=1", overrides = {{ share_r_equals_t = 1.0 }} }}]

[[grid]]
name = "demos"
methods = ["mp1", "flowpolicy"]
tasks = {TASKS}
seeds = [0]
variants = [{{ name = "n_demos=2", overrides = {{ n_demos = 2 }} }},
            {{ name = "n_demos=5", overrides = {{ n_demos = 5 }} }}]

[[grid]]
name = "cfg_form"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{{ name = "released" }},
            {{ name = "learned_null", overrides = {{ cfg_form = "learned_null" }} }}]

[[grid]]
name = "nfe"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{{ name = "nfe=1", runtime = {{ nfe = 1 }} }},
            {{ name = "nfe=2", runtime = {{ nfe = 2 }} }}]
{COMPARISONS}"""


@pytest.fixture(scope="module")
def report(tmp_path_factory, fake_runs):
    tmp = tmp_path_factory.mktemp("ablations")
    exp = tmp / "abl.toml"
    exp.write_text(EXPERIMENT)
    results = tmp / "results"
    fake_runs(exp, results, lambda job: job.variant != "learned_null")  # never run
    return exp, results, build_report(str(exp), results_root=results, out=tmp / "report")


def test_the_report_holds_only_its_own_tables_and_figures(report):
    _, _, path = report
    tables = {p.stem for p in (path.parent / "tables").glob("*.md")}
    assert tables == {
        "comparisons", "summary", "dispersive", "dispersive_per_task", "flow_ratio",
        "cfg_form", "cfg_form_per_task", "demos", "nfe_ddim",
    }  # fmt: skip
    figures = {p.stem for p in (path.parent / "figures").glob("*.png")}
    assert figures == {"paired", "flow_ratio", "success_vs_demos", "success_vs_nfe"}
    text = path.read_text()
    assert "### Table 1" not in text and "### Table 2" not in text
    assert "- CFG form: learned_null − released: no task has runs of both yet." in text
    assert "- Scale: the smoke profile trains" in text  # a reduced profile says what it means
    demos = next(ln for ln in text.splitlines() if ln.startswith("- Demos, MP1 − FlowPolicy"))
    verdict = demos.split("Verdict: ")[1]  # one verdict, or one per number of demos
    assert verdict.endswith("at every number of demos.") or verdict.count("demos: ") == 2


def test_the_paired_difference_is_the_records_mean_difference(report):
    exp, results, path = report
    df = collect(str(exp), results)
    d = df[(df.group == "dispersive") & (df.state == "done")]
    on = d[d.variant == "on"].set_index("task").top5.astype(float)
    off = d[d.variant == "off"].set_index("task").top5.astype(float)
    want = 100 * float((on - off.reindex(on.index)).mean())
    table = pd.read_csv(path.parent / "tables" / "comparisons.csv")
    row = table[table["Comparison (X − Y)"] == "dispersive loss: on − off"].iloc[0]
    assert row["Tasks"] == 5
    mean, interval = row["Mean difference, points [95% CI]"].split(" [")
    assert float(mean) == pytest.approx(want, abs=0.051)
    lo, hi = (float(v) for v in interval.rstrip("]").split(", "))
    assert lo <= float(mean) <= hi  # five tasks: an interval over tasks
    ends = table[table["Comparison (X − Y)"].str.startswith("flow ratio ends")].iloc[0]
    assert ends["Tasks"] == 2 and "[" not in ends["Mean difference, points [95% CI]"]
    assert ends["Verdict"].startswith("cannot settle (2 tasks")


def test_a_standard_report_leaves_out_figures_of_groups_it_lacks(tmp_path, fake_runs):
    exp = tmp_path / "plain.toml"
    exp.write_text('profile = "smoke"\n[[grid]]\nmethods = ["mp1"]\ntasks = ["door-open"]\n'
                   "seeds = [0]\n")  # fmt: skip
    fake_runs(exp, tmp_path / "results")
    text = build_report(str(exp), tmp_path / "results", tmp_path / "out").read_text()
    assert "success_vs_demos" not in text and "success_vs_nfe" not in text
    assert "learning_curves" in text and "No run of it" not in text


READINGS = tuple(claim("flow_ratio")["readings"])  # the paper's flow ratio read two ways


def _comp(lo: float, hi: float, sign: int = 1, paper_diff: float | None = None) -> Comparison:
    return Comparison("pair", "x − y", "claim", sign, paper_diff, tasks=("a",) * 5,
                      diffs=(1.0,) * 5, mean=(lo + hi) / 2, lo=lo, hi=hi)  # fmt: skip


@pytest.mark.parametrize(
    ("lo", "hi", "sign", "verdict"),
    [
        (1.0, 5.0, 1, "supports its direction"),
        (1.0, 5.0, -1, "contradicts it"),
        (-5.0, -1.0, 1, "contradicts it"),
        (-1.0, 5.0, 1, "cannot settle (the interval includes 0)"),
        (1.0, 5.0, 0, "X − Y > 0 (the paper makes no claim)"),
    ],
)
def test_the_verdict_follows_the_interval(lo, hi, sign, verdict):
    assert _comp(lo, hi, sign).verdict() == verdict


def test_a_claim_read_two_ways_gets_the_reading_the_interval_supports():
    ends = dataclasses.replace(_comp(1.0, 5.0, 0), shape="ends", readings=READINGS)
    assert ends.verdict() == "the code's reading"  # X (share 0) above Y (share 1)
    assert dataclasses.replace(ends, lo=-5.0, hi=-1.0).verdict() == "the text's reading"
    assert dataclasses.replace(ends, lo=-1.0).verdict().startswith("cannot settle")


def test_the_verdict_says_whether_the_papers_difference_is_inside():
    assert _comp(1.0, 5.0, 1, 4.4).verdict() == "supports its direction; the paper's +4.4 is inside"
    assert _comp(6.0, 9.0, 1, 4.4).verdict().endswith("the paper's +4.4 is outside")
    assert _comp(-6.0, 2.4, 1, 4.4).verdict() == (
        "cannot settle (the interval includes 0); the paper's +4.4 is outside"
    )


def test_no_interval_and_no_runs_settle_nothing():
    few = Comparison("pair", "x − y", "c", 1, tasks=("a", "b"), diffs=(30.0, 40.0), mean=35.0)
    assert (
        math.isnan(few.lo) and few.verdict() == "cannot settle (2 tasks: too few for an interval)"
    )
    assert Comparison("pair", "x − y", "c", 1).verdict() == "no runs yet"


def test_equal_on_every_task_settles_nothing():
    """Both methods failing everywhere gives a zero-width interval at 0: no finding."""
    zero = compare(_runs([(t, 0, 0.0) for t in "abcd"]), _runs([(t, 0, 0.0) for t in "abcd"]),
                   "methods", "x − y", sign=1)  # fmt: skip
    assert (zero.lo, zero.hi) == (0.0, 0.0)
    assert zero.verdict() == "cannot settle (equal on every task, both at 0%)"
    tied = compare(_runs([(t, 0, 0.5) for t in "abc"]), _runs([(t, 0, 0.5) for t in "abc"]),
                   "methods", "x − y", sign=1)  # fmt: skip
    assert tied.verdict() == "cannot settle (equal on every task)"


def _runs(rows):
    return pd.DataFrame(rows, columns=["task", "seed", "top5"]).assign(state="done")


def test_the_interval_is_a_t_interval_and_uneven_seeds_pair_by_task():
    x = _runs([("a", 0, 0.9), ("a", 1, 0.8), ("b", 0, 0.9), ("c", 1, 0.9)])
    y = _runs([("a", 0, 0.1), ("b", 0, 0.1), ("c", 0, 0.1), ("d", 0, 0.5)])  # d: Y only
    c = compare(x, y, "pair", "x − y", sign=1)
    assert c.tasks == ("a", "b", "c") and c.diffs == pytest.approx((75.0, 80.0, 80.0))
    assert c.poi[0] == 1.0  # X beats Y on every run, whichever seeds each task has
    five = compare(_runs([(t, 0, v) for t, v in zip("abcde", (0.3, 0.3, 0.2, 0.2, 0.0))]),
                   _runs([(t, 0, 0.1) for t in "abcde"]), "pair", "x − y")  # fmt: skip
    half = 2.776445 * np.std([20, 20, 10, 10, -10], ddof=1) / math.sqrt(5)  # t(4) quantile
    assert (five.lo, five.hi) == pytest.approx((10 - half, 10 + half))
    assert five.verdict() == "cannot settle (the interval includes 0)"  # a bootstrap says > 0


def test_the_flow_reading_follows_the_measured_ends():
    assert "the code's reading" in flow_reading(_comp(40.0, 80.0))
    assert "lower at share 1" in flow_reading(_comp(40.0, 80.0))
    assert "a collapse like the paper's" in flow_reading(_comp(40.0, 80.0))
    assert "no collapse like the paper's 70 points" in flow_reading(_comp(1.0, 8.0))
    assert "the text's reading" in flow_reading(_comp(-40.0, -10.0))
    assert "cannot tell the readings apart" in flow_reading(_comp(-10.0, 40.0))
    assert "outside it at either end" in flow_reading(_comp(-10.0, 40.0))  # 70 is neither
    low = dataclasses.replace(_comp(-10.0, 40.0), shape="ends", levels=(19.0, 11.0))
    assert "cannot happen at this scale" in flow_reading(low)  # 19%: no room to fall 70
    high = dataclasses.replace(low, levels=(90.0, 85.0))
    settled = dataclasses.replace(low, lo=1.0, hi=20.0, mean=10.0, levels=(18.0, 8.0))
    assert "falls from 18% to 8%, losing 56% of the higher end's success" in flow_reading(settled)
    assert "the paper's falls from 73% to 2% (97%)" in flow_reading(settled)
    assert "neither end collapses here" in flow_reading(high)
    assert "under the code's reading lies inside" in flow_reading(_comp(-10.0, 80.0))
    assert "under either reading lies inside" in flow_reading(_comp(-75.0, 80.0))
    few = Comparison("ends", "ends", "", 0, tasks=("a", "b"), diffs=(5.0, 6.0), mean=5.5)
    assert "too few for an interval" in flow_reading(few)


@pytest.mark.parametrize(
    ("spec", "says"),
    [
        ({"group": "g", "shape": "middle"}, "shape 'middle' is not one of pair, ends, trend"),
        ({"group": "g", "x": "on"}, "shape 'pair' is not one of"),  # a pair names x and y
        ({"group": "g", "shape": "ends", "colour": 1}, "has unknown key(s) colour"),
        ({"group": "g", "shape": "ends", "claim": "nope"}, "no paper claim named 'nope'"),
    ],
)
def test_a_declared_comparison_is_checked_in_one_line(spec, says):
    from mp1bench.errors import UserError
    from mp1bench.report.ablations import declared

    with pytest.raises(UserError) as err:
        declared({"name": "e", "analysis": {"comparisons": [spec]}})
    assert says in str(err.value) and "\n" not in str(err.value)


def test_the_built_in_comparisons_test_the_papers_claims():
    from mp1bench.report.ablations import declared

    specs = declared(load_experiment("ablations"))
    assert [s["claim"] for s in specs if "claim" in s] == [
        "dispersive", "flow_ratio", "demos_gap", "demos_trend",
    ]  # fmt: skip
    assert {s["shape"] for s in specs} == {"pair", "ends", "trend", "methods"}
