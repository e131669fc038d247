"""build_report on the tiny fake store (conftest.py): every table and figure, missing cells
kept, the paper beside every cell."""

import struct

from mp1bench.report import build_report
from mp1bench.report.plots import DPI, FIGSIZE

FIGURES = ["success_vs_time", "learning_curves", "success_vs_demos", "success_vs_nfe", "iqm"]
TABLES = ["table1", "inference", "dispersive", "flow_ratio", "cfg_form", "per_task", "iqm"]


def _png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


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
