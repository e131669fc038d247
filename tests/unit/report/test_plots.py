"""Figures are drawn at one size with no machine metadata, curves beside a sweep are drawn,
and the paired-difference panels accept a comparison without an interval."""

import math
import struct

import matplotlib.colors
import pandas as pd
import pytest
from PIL import Image

from mp1bench.report import plots
from mp1bench.report.ablations.figures import paired_differences

SIZE = (int(plots.FIGSIZE[0] * plots.DPI), int(plots.FIGSIZE[1] * plots.DPI))


def _size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_a_sweep_with_curves_beside_is_drawn_at_the_house_size(tmp_path):
    sweep = pd.DataFrame({"method": ["MP1"] * 2, "x": [0.0, 1.0], "mean": [50.0, 40.0],
                          "std": [float("nan"), 5.0]})  # fmt: skip
    beside = {"paper": pd.DataFrame({"x": [0.0, 1.0], "mean": [72.6, 2.4]}), "empty": sweep[:0]}
    path = plots.sweep_plot(sweep, "share", "title", tmp_path / "s.png", "sub", beside=beside)
    assert _size(path) == SIZE
    with Image.open(path) as img:
        assert "Software" not in img.info  # nothing of the machine that drew it


def test_paired_differences_with_and_without_an_interval(tmp_path):
    panels = [
        ("on − off", ["a", "b", "c"], [1.0, -2.0, 5.0], 1.3, -1.0, 4.0),
        ("ends", ["a"], [3.0], 3.0, math.nan, math.nan),
    ]
    path = paired_differences(panels, "title", tmp_path / "p.png", "sub")
    assert _size(path) == SIZE


def test_a_method_has_one_colour_in_every_figure():
    """MP1 is drawn in the same colour whichever names a figure uses and in whatever order."""
    a = plots.method_colours(["FlowPolicy", "MP1"])
    b = plots.method_colours(["mp1", "dp3", "DP3 (DDIM steps)", "Simple DP3"])
    assert a["MP1"] == b["mp1"] == plots.METHOD_COLOURS["mp1"]
    assert b["dp3"] == b["DP3 (DDIM steps)"] != b["Simple DP3"]  # a note after the label
    spare = plots.method_colours(["my_policy", "MP1", "other"])  # plugins: the free colours
    assert len({spare["my_policy"], spare["other"], spare["MP1"]}) == 3
    assert not {spare["my_policy"], spare["other"]} & set(plots.METHOD_COLOURS.values())


def test_a_shared_success_axis_reaches_the_highest_panel():
    """The NFE panel's means sit near 45, the DDIM panel's near 58: one axis from 0 holds both."""
    nfe = pd.DataFrame({"mean": [48.0, 42.0], "std": [float("nan"), 3.0]})
    ddim = pd.DataFrame({"mean": [49.0, 58.0], "std": [float("nan")] * 2})
    assert plots._success_top([nfe, ddim]) == pytest.approx(1.1 * 58.0 + 2)
    assert plots._success_top([pd.DataFrame({"mean": [99.0]})]) == 105.0  # capped


def test_the_iqm_legend_shows_an_interval_bar_only_when_bars_are_drawn(tmp_path, monkeypatch):
    """Bars take their method's colour; with no interval to draw, the legend has no bar."""
    drawn = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, *_, **__: drawn.append(fig))
    iqm = pd.DataFrame({"method": ["MP1", "DP3"], "iqm": [40.0, 50.0], "lo": [30.0, 35.0],
                        "hi": [55.0, 60.0], "interval": ["tasks", "tasks"]})  # fmt: skip
    plots.iqm_plot(iqm, tmp_path / "a.png", "sub")
    none = iqm.assign(lo=math.nan, hi=math.nan, interval="none (one task)")
    plots.iqm_plot(none, tmp_path / "b.png", "sub")
    with_ci, without = ([t.get_text() for t in f.axes[0].get_legend().get_texts()] for f in drawn)
    assert with_ci == ["95% bootstrap CI", "IQM"] and without == ["IQM"]
    bars = drawn[0].axes[0].collections[0].get_colors()  # sorted by IQM: MP1, then DP3
    want = [plots.METHOD_COLOURS["mp1"], plots.METHOD_COLOURS["dp3"]]
    assert [matplotlib.colors.to_hex(c[:3]) for c in bars] == [
        matplotlib.colors.to_hex(w) for w in want
    ]


def test_figures_name_each_methods_task_count_only_while_the_counts_differ(tmp_path, monkeypatch):
    """A campaign under way: FlowPolicy's IQM over 8 easy tasks beside MP1's over 34 says so,
    on the IQM axis and in the legend of our panel of success vs time (the paper's is 37 each);
    once every method has every task the labels are the plain names again."""
    drawn = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, *_, **__: drawn.append(fig))
    iqm = pd.DataFrame({"method": ["MP1", "FlowPolicy"], "iqm": [80.0, 99.0],
                        "lo": [70.0, 85.0], "hi": [90.0, 100.0], "interval": ["tasks"] * 2,
                        "tasks": [34, 8]})  # fmt: skip
    plots.iqm_plot(iqm, tmp_path / "a.png", "sub")
    plots.iqm_plot(iqm.assign(tasks=34), tmp_path / "b.png", "sub")
    uneven, even = ([t.get_text() for t in f.axes[0].get_yticklabels()] for f in drawn)
    assert uneven == ["MP1 (34 tasks)", "FlowPolicy (8 tasks)"]  # sorted by IQM
    assert even == ["MP1", "FlowPolicy"]
    drawn.clear()
    pts = pd.DataFrame({"method": ["MP1", "FlowPolicy"], "infer_ms": [3.0, 4.0],
                        "success": [76.0, 92.0], "paper_ms": [22.0, 20.0],
                        "paper_success": [78.9, 71.6], "tasks": [34, 1]})  # fmt: skip
    plots.scatter_success_time(pts, tmp_path / "c.png", "sub")
    ours, theirs = ([t.get_text() for t in ax.texts] for ax in drawn[0].axes[:2])
    assert ours == theirs == ["MP1", "FlowPolicy"]  # beside the dots: short, they must fit
    legend = [t.get_text() for t in drawn[0].axes[0].get_legend().get_texts()]
    assert legend == ["MP1 (34 tasks)", "FlowPolicy (1 task)"]  # ours only: the paper's is 37
