"""build_report on a tiny store written by the test: every table and figure, missing cells kept."""

import struct

import pytest

from mp1bench.report import build_report
from mp1bench.report.collect import collect
from mp1bench.report.plots import DPI, FIGSIZE

EXPERIMENT = """
profile = "smoke"
notes = ["a test store of fake runs"]

[[grid]]
name = "main"
methods = ["mp1", "dp3"]
tasks = ["door-open", "button-press"]
seeds = [0, 1]

[[grid]]
name = "nfe"
methods = ["mp1"]
tasks = ["door-open", "button-press"]
seeds = [0, 1]
variants = [{ name = "nfe=1", runtime = { nfe = 1 } }, { name = "nfe=2", runtime = { nfe = 2 } }]

[[grid]]
name = "demos"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "n_demos=2", overrides = { n_demos = 2 } },
            { name = "n_demos=5", overrides = { n_demos = 5 } }]

[[grid]]
name = "dispersive"
methods = ["mp1"]
tasks = ["adroit-pen", "door-open"]
seeds = [0]
variants = [{ name = "on" }, { name = "off", overrides = { dispersive = false } }]

[[grid]]
name = "flow_ratio"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "share_r_eq_t=0", overrides = { share_r_equals_t = 0.0 } },
            { name = "share_r_eq_t=1", overrides = { share_r_equals_t = 1.0 } }]

[[grid]]
name = "cfg_form"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "released" },
            { name = "learned_null", overrides = { cfg_form = "learned_null" } }]
"""
MISSING = ("dp3", "button-press", 1)
FIGURES = ["success_vs_time", "learning_curves", "success_vs_demos", "success_vs_nfe", "iqm"]
TABLES = ["table1", "inference", "dispersive", "flow_ratio", "cfg_form", "per_task", "iqm"]


@pytest.fixture(scope="module")
def store(tmp_path_factory, fake_runs):
    tmp = tmp_path_factory.mktemp("report")
    exp = tmp / "tiny.toml"
    exp.write_text(EXPERIMENT)
    results = tmp / "results"

    def keep(job) -> bool:
        key = (job.spec.method, job.spec.task, job.spec.seed)
        return key != MISSING and job.spec.task != "adroit-pen"  # adroit-pen: never run

    fake_runs(exp, results, keep)
    return exp, results, tmp / "report"


def _png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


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


def test_build_report_writes_every_table_and_figure(store):
    exp, results, out = store
    report = build_report(str(exp), results_root=results, out=out)
    assert report == out / "REPORT.md"
    for name in TABLES:
        for ext in ("md", "tex", "csv"):
            assert (out / "tables" / f"{name}.{ext}").stat().st_size > 0, (name, ext)
    for name in FIGURES:
        png = out / "figures" / f"{name}.png"
        assert _png_size(png) == (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI)), name
    text = report.read_text()
    assert "no data" not in text and "reduced profile: not comparable" in text.lower()
    assert "profile smoke; epochs 2; 4 episodes per evaluation; seeds 0, 1" in text
    t1 = (out / "tables" / "table1.md").read_text()
    assert "(paper 88.2±1.1)" in t1 and "— missing (paper 100±0)" in t1  # hammer not run
    assert "[2/21 tasks]" in t1 and "Reduced profile: not comparable" in t1
    per_task = (out / "tables" / "per_task.csv").read_text()
    assert "main,default,DP3,button-press,easy,1/2," in per_task  # the missing seed is counted
    assert "not run" in per_task
    disp = (out / "tables" / "dispersive.md").read_text()
    assert "— missing (paper 69±2 †)" in disp  # adroit-pen, not run; door and pen swapped there
    flow = (out / "tables" / "flow_ratio.md").read_text()
    assert "ratio=share: 72.6±3.0; ratio=1-share: 2.4±1.0" in flow and "r ≠ t" in flow
    videos = text.split("## Rollout videos (final evaluation)")[1]
    assert "[epoch2_s1](../results/records/" in videos and "videos/epoch2_s1.gif)" in videos


def test_collect_marks_tasks_of_uninstalled_suites(tmp_path):
    exp = tmp_path / "other.toml"
    exp.write_text(
        'profile = "smoke"\n[[grid]]\nmethods = ["mp1"]\ntasks = ["door-open", "other-suite-task"]'
        "\nseeds = [0]\n"
    )
    df = collect(str(exp), tmp_path / "results")
    other = df[df.task == "other-suite-task"]
    assert list(other.state) == ["missing"] and list(other.detail) == ["task not installed"]
