"""build_report on the tiny fake store (conftest.py): every table and figure, missing cells
kept, the paper beside every cell."""

import os
import shutil
import struct
import time

import pytest

from mp1bench.errors import UserError
from mp1bench.files import _umask
from mp1bench.report import build_report
from mp1bench.report import sections as sec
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
    assert "Profile smoke; epochs 2; 4 episodes per evaluation; seeds 0, 1" in text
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


def _stub_builder(monkeypatch, during=None):
    """Make every build return sections that write REPORT.md and two tables naming its build
    number; the first build calls `during()` (a second writer into the same folder) half-way,
    after writing the first table."""
    import mp1bench.report.build as build

    count = []

    def builder(job):
        count.append(job.out_dir)
        n = len(count)
        (job.out_dir / "tables").mkdir(parents=True, exist_ok=True)
        (job.out_dir / "tables" / "a.md").write_text(f"build {n}\n")
        if n == 1 and during is not None:
            during()
        return [sec.TextFile("tables/b.md", f"build {n}\n"), sec.Paragraph(f"build {n}")]

    monkeypatch.setattr(build, "builder_of", lambda kind: builder)
    return count


def test_reports_built_at_once_into_one_folder_each_have_their_own_scratch(
    store, tmp_path, monkeypatch
):
    """A second report into the same --out, started while the first builds, neither deletes
    the first's files nor mixes with them; no scratch folder is left."""
    exp, results, _ = store
    out = tmp_path / "shared"

    def second():
        build_report(str(exp), results_root=results, out=out)

    scratch = _stub_builder(monkeypatch, during=second)
    report = build_report(str(exp), results_root=results, out=out)
    assert scratch[0] != scratch[1]
    assert report.read_text() == "build 1\n"  # the last swapped in is whole, not a mix
    assert {p.read_text() for p in (out / "tables").iterdir()} == {"build 1\n"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared"]


def test_the_swap_waits_for_a_writer_holding_the_lock(tmp_path, monkeypatch):
    """_move_into_place takes an exclusive lock beside the folder: while another writer holds
    it the folder is untouched; then the new report replaces the old one whole (by the atomic
    exchange, and by the two renames where there is none); no lock file is left."""
    import threading

    import mp1bench.report.build as build
    from mp1bench.records.lock import waiting_lock

    out = tmp_path / "rep"
    for exchange in (True, False):
        if not exchange:
            monkeypatch.setattr(build, "_exchange", lambda a, b: False)
        out.mkdir(exist_ok=True)
        (out / "REPORT.md").write_text("old\n")
        aside = tmp_path / f".rep.{exchange}.building"
        aside.mkdir()
        (aside / "REPORT.md").write_text("new\n")
        with waiting_lock(tmp_path / ".rep.lock"):
            swap = threading.Thread(target=build._move_into_place, args=(aside, out))
            swap.start()
            time.sleep(0.3)
            assert (out / "REPORT.md").read_text() == "old\n" and swap.is_alive()
        swap.join(10)
        assert (out / "REPORT.md").read_text() == "new\n"
        shutil.rmtree(aside, ignore_errors=True)  # build_report's own clean-up
        assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_a_killed_builds_scratch_is_removed_by_the_next_build(store, tmp_path, monkeypatch):
    exp, results, _ = store
    stale, live = tmp_path / ".rep.abc.building", tmp_path / ".rep.def.building"
    for folder in (stale, live):
        (folder / "tables").mkdir(parents=True)
    for path in (stale, stale / "tables"):
        os.utime(path, (time.time() - 7200, time.time() - 7200))
    _stub_builder(monkeypatch)
    build_report(str(exp), results_root=results, out=tmp_path / "rep")
    assert not stale.exists() and live.exists()
    assert (tmp_path / "rep").stat().st_mode & 0o777 == 0o777 & ~_umask()


def test_the_builder_is_the_one_its_report_key_names(tmp_path):
    import mp1bench.report.build as build
    from mp1bench.grid import REPORTS

    assert set(build.BUILDERS) == set(REPORTS)  # every report grid.py accepts has a builder
    assert all(callable(build.builder_of(kind)) for kind in build.BUILDERS)
    with pytest.raises(UserError) as err:
        build.builder_of("tabel1")
    assert str(err.value) == (
        "no report named 'tabel1': the reports are standard, scaling, ablations"
    )
