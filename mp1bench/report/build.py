"""Build an experiment's report: tables (Markdown, LaTeX, CSV), figures (PNG) and REPORT.md.

What the tables and figures are is declared in `table_defs.py` and `figure_defs.py`; this
module collects the runs once, writes each declared table and figure, and the REPORT.md that
shows them."""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench.errors import UserError
from mp1bench.files import _umask
from mp1bench.grid import load_experiment
from mp1bench.profiles import load_profile
from mp1bench.records import protocols
from mp1bench.records.layout import no_records_note
from mp1bench.records.layout import results_root as _root
from mp1bench.records.lock import waiting_lock
from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import plots
from mp1bench.report import tables as tb
from mp1bench.report.budgets import budget_lines
from mp1bench.report.collect import collect
from mp1bench.report.figure_defs import FIGURE_GROUPS, FIGURES
from mp1bench.report.job import ReportJob
from mp1bench.report.table_defs import TABLES, dedup, label, main_tasks

log = logging.getLogger(__name__)
LINKED = ("per_task",)  # tables too long for REPORT.md: written to their files and linked


def _beside(
    df: pd.DataFrame, tasks: pd.DataFrame, root: Path, reference: str | None
) -> dict[str, tuple[pd.DataFrame, str, str]]:
    """Return the tables that set the runs beside the paper (see beside_paper.py);
    `reference` is the experiment's reference method (improvement is of it over the others)."""
    out: dict[str, tuple[pd.DataFrame, str, str]] = {}
    main_cells = agg.main_rows(df)
    if (main_cells.state == "done").any():
        out["suite_iqm"] = (
            bp.suite_table(main_cells, reference),
            "Robust statistics per suite: IQM of top-5 success and probability of improvement",
            "95% percentile intervals, 2000 seeded resamples; 'Interval' says which bootstrap",
        )
    nfe = bp.nfe_table(tasks)
    if len(nfe):
        out["nfe_ddim"] = (
            nfe,
            "Success (%) vs NFE / DDIM steps: re-evaluations of the final weights",
            "mean over tasks of one re-evaluation per run (the inference-only variants)",
        )
    lat, source = bp.latency_table(root)
    if len(lat):
        out["latency"] = (
            lat,
            "Inference time: a dedicated `mp1bench latency` run beside the paper's RTX 4090",
            f"ours {source}, untrained weights at the named size; the paper's on an RTX 4090 "
            "at the paper's size: not the same machine, nor the same size",
        )
    return out


def _video_lines(df: pd.DataFrame, out_dir: Path) -> list[str]:
    """Return the report's links to the final evaluation's rollout videos (none: no lines)."""
    rows = df[df.videos.map(lambda v: isinstance(v, list) and len(v) > 0)]
    if rows.empty:
        return []
    lines = ["## Rollout videos (final evaluation)", ""]
    for _, r in rows.drop_duplicates("run_id").iterrows():
        links = ", ".join(f"[{Path(v).stem}]({os.path.relpath(v, out_dir)})" for v in r.videos)
        lines.append(f"- {label(r.method)} on {r.task}, seed {r.seed}: {links}")
    return [*lines, ""]


def build_report(
    experiment: str,
    results_root: str | Path | None = None,
    out: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> Path:
    """Write the tables (<out>/tables/*.{md,tex,csv}), figures (<out>/figures/*.png) and
    <out>/REPORT.md of `experiment` (default out: <results>/reports/<name>) and return the path
    of REPORT.md. Raises UserError for an unknown experiment or a corrupt run file."""
    root = _root(results_root)
    exp = load_experiment(experiment)
    if note := no_records_note(root):
        raise UserError(note)
    out_dir = Path(out) if out is not None else root / "reports" / exp["name"]
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_scratch(out_dir)
    # a scratch folder of this build's own: builds at once into one folder never share one
    aside = Path(
        tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.", suffix=".building")
    )
    try:
        aside.chmod(0o777 & ~_umask())  # mkdtemp's 0700 would outlive the swap
        _builder(exp.get("report", "standard"))(
            ReportJob(exp, experiment, root, aside, profile, seeds)
        )
        _move_into_place(aside, out_dir)
    finally:
        shutil.rmtree(aside, ignore_errors=True)
    report = out_dir / "REPORT.md"
    log.info("wrote %s", report)
    return report


STALE_SCRATCH_S = 3600.0
"""A scratch folder of a build that wrote nothing for this long is a killed build's."""


def _remove_stale_scratch(out_dir: Path) -> None:
    """Remove the scratch folders of `out_dir`'s killed builds (none written for an hour)."""
    for folder in out_dir.parent.glob(f".{out_dir.name}.*"):
        if folder.is_dir() and folder.name.endswith((".building", ".old")):
            try:
                newest = max(p.stat().st_mtime for p in [folder, *folder.rglob("*")])
            except OSError:  # removed meanwhile
                continue
            if time.time() - newest > STALE_SCRATCH_S:
                shutil.rmtree(folder, ignore_errors=True)


def _builder(kind: str) -> Callable[[ReportJob], Any]:
    """Return the builder of a report kind (grid.REPORTS); the scaling and ablations builders
    are imported only when asked for."""
    if kind == "scaling":
        from mp1bench.report.scaling import build_scaling_report

        return build_scaling_report
    if kind == "ablations":
        from mp1bench.report.ablations import build_ablations_report

        return build_ablations_report
    return _build_standard


def keep_same_pictures(new: Path, current: Path) -> int:
    """Give each PNG of the new build whose pixels equal the current report's the current
    file's bytes (a rebuild from the same records then leaves git's tree clean, even where the
    PNG encoder's output wobbles); return how many were kept."""
    import numpy as np
    from PIL import Image

    kept = 0
    for png in new.rglob("*.png"):
        before = current / png.relative_to(new)
        if not before.is_file():
            continue
        try:
            with Image.open(png) as a, Image.open(before) as b:
                same = a.size == b.size and np.array_equal(np.asarray(a), np.asarray(b))
        except OSError:
            continue
        if same:
            shutil.copyfile(before, png)
            kept += 1
    return kept


def _move_into_place(aside: Path, out_dir: Path) -> None:
    """Replace `out_dir` by the report built in `aside`, one writer at a time (a lock beside
    `out_dir`: a second writer waits): one atomic exchange of the two folders where the kernel
    has it, else two renames; a report killed while it is built leaves the previous one
    whole, never a mix of two builds. `aside` holds the previous report afterwards."""
    with waiting_lock(out_dir.parent / f".{out_dir.name}.lock"):
        keep_same_pictures(aside, out_dir)
        if out_dir.exists() and _exchange(aside, out_dir):
            return
        old = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.", suffix=".old"))
        try:
            if out_dir.exists():
                os.replace(out_dir, old)  # onto an empty folder: allowed
            aside.rename(out_dir)
        finally:
            shutil.rmtree(old, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap folders `a` and `b` in one step (Linux renameat2 RENAME_EXCHANGE); return False
    where the C library or the file system has no such call."""
    name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(name, use_errno=True) if name else None
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    done = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return done == 0


def _build_standard(job: ReportJob) -> None:
    """Write the standard report (Table 1 and its groups beside the paper) into `job.out_dir`."""
    exp, experiment, root, out_dir = job.exp, job.experiment, job.root, job.out_dir
    df = collect(experiment, root, job.profile, job.seeds)
    df.attrs["reference"] = exp.get("reference")  # the method tables test improvement of
    tasks = agg.per_task(df)
    (out_dir / "tables").mkdir(parents=True, exist_ok=True)
    tasks.to_csv(out_dir / "tables" / "cells.csv", index=False)
    main = dedup(main_tasks(tasks))
    points, corr = bp.ours_vs_paper(main)
    lines = _header_lines(exp, df, main, corr)
    lines += _table_lines(df, tasks, root, exp.get("reference"), out_dir / "tables")
    lines += _figure_lines(df, tasks, points, corr, out_dir / "figures")
    compare = load_profile(job.profile).compare_with if job.profile else ""
    if compare:  # a longer budget of another profile: the two side by side, top-5 vs final
        lines += budget_lines(df, job, compare, out_dir / "tables", out_dir / "figures")
    head = bp.headline_table(main)
    if len(head):  # what the README shows (scripts/readme_results.py)
        caption = tb.caption_of(
            "Headline: mean success per method", agg.provenance(agg.main_rows(df))
        )
        tb.write_table(head, "headline", caption, out_dir / "tables")
    lines += _video_lines(df, out_dir)
    (out_dir / "REPORT.md").write_text("\n".join(lines))


def _header_lines(exp: dict[str, Any], df: pd.DataFrame, main: pd.DataFrame, corr: dict) -> list:
    """Return REPORT.md's title, provenance, summary and the notes on its statistics (`main`:
    the per-task rows of the main grid, one per cell)."""
    name = exp["name"]
    lines = [f"# Report: {name}", "", tb.caption_of(f"Experiment {name}", agg.provenance(df)), ""]
    lines += bp.summary_lines(df, main, exp.get("reference"), corr)
    lines += [f"- note: {n}" for n in exp.get("notes", [])]
    return lines + [
        f"- std: population std over seeds (ddof={protocols.DEFAULT_DDOF}); the paper does not "
        "say which std it reports (ddof=1 would be 1.22x larger with 3 seeds).",
        "- score per run: mean of the 5 best evaluation success rates (all when fewer than 5); "
        "NFE / DDIM sweeps are one re-evaluation of the final checkpoint.",
        f"- missing cells: {int((df.state == 'missing').sum())} of {len(df)} grid cells "
        "(shown as '— missing', never dropped).",
        "",
    ]


def _table_lines(
    df: pd.DataFrame, tasks: pd.DataFrame, root: Path, reference: str | None, tdir: Path
) -> list[str]:
    """Write every declared table and those beside the paper; return their REPORT.md lines."""
    prov = agg.provenance(df)
    # an experiment's report holds its own tables: a group table of a group it lacks is left
    # out, and one whose every cell is missing is one line that says so
    own = [t for t in TABLES if t.cells != "group" or (df.group == t.name).any()]
    made = {t.name: (t.build(df, tasks), t.title, t.caption, t.provenance_cells(df)) for t in own}
    for tname, (table, title, extra) in _beside(df, tasks, root, reference).items():
        made[tname] = (table, title, extra, df)
    lines = ["## Tables", ""]
    for tname, (table, title, extra, cells) in made.items():
        if len(cells) and (cells.state == "missing").all():
            lines += [f"### {title}", "", f"No run of it is done yet ({len(cells)} cells).", ""]
            continue
        caption = tb.caption_of(title, agg.provenance(cells) if len(cells) else prov, extra)
        tb.write_table(table, tname, caption, tdir)
        if tname in LINKED:  # one row per task and variant: its own file, linked
            lines += [
                f"### {title}",
                "",
                f"{len(table)} rows, one per (method, task, variant): "
                f"[tables/{tname}.md](tables/{tname}.md) (also `.csv`, `.tex`).",
                "",
            ]
            continue
        lines += [
            f"### {title}",
            "",
            tb.to_markdown(table, caption),
            f"Files: `tables/{tname}.md`, `tables/{tname}.tex`, `tables/{tname}.csv`",
            "",
        ]
    return lines


def _figure_lines(
    df: pd.DataFrame, tasks: pd.DataFrame, points: pd.DataFrame, corr: dict, fdir: Path
) -> list[str]:
    """Draw every declared figure and ours against the paper; return their REPORT.md lines."""
    own = {  # an experiment's report holds its own figures: none of a group it lacks
        name: draw
        for name, draw in FIGURES.items()
        if name not in FIGURE_GROUPS or df.group.isin(FIGURE_GROUPS[name]).any()
    }
    figures = {name: draw(df, tasks, fdir) for name, draw in own.items()}
    title = "Ours against the paper" + "".join(
        f"; {k.replace('_', ' ')} {v:.2f}" for k, v in corr.items() if k.endswith("rho")
    )
    sub_text = tb.caption_of("", agg.provenance(agg.main_rows(df)))
    figures["ours_vs_paper"] = (
        plots.ours_vs_paper_plot(points, fdir / "ours_vs_paper.png", sub_text, title)
        if len(points)
        else "no data (no finished run in a column the paper reports)"
    )
    lines = ["## Figures", ""]
    for fname, res in figures.items():
        if isinstance(res, Path):
            lines += [f"### {fname}", "", f"![{fname}](figures/{res.name})", ""]
        else:
            lines += [f"### {fname}", "", res, ""]
    return lines
