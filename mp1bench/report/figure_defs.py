"""The report's figures, declared as data: `FIGURES` maps a name to the function that draws it
from the run cells (`df`) and per-task cells (`tasks`) into a folder, returning the PNG's
path or, when its data is absent, the reason. Numbers come from `aggregate.py`; drawing is
`plots.py`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import paper, plots
from mp1bench.report import tables as tb
from mp1bench.report.table_defs import dedup, label, main_tasks

Figure = Callable[[pd.DataFrame, pd.DataFrame, Path], "Path | str"]


def _sub(cells: pd.DataFrame) -> str:
    return tb.caption_of("", agg.provenance(cells))


def success_vs_time(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Mean success against inference ms per method, the paper's points beside."""
    main = dedup(main_tasks(tasks))
    pts = []
    for m, t in main[main.n_done > 0].groupby("method", sort=False):
        red = agg.reduce_columns({"all": t}, "mean", "std")["all"]
        ms = agg.reduce_columns({"all": t}, "infer_ms", "infer_std")["all"]
        pm = paper.paper_value("inference", m, "average")
        ps = paper.paper_value("table1", m, "average")
        pts.append(
            {
                "method": label(m),
                "infer_ms": ms["mean"],
                "success": red["mean"],
                "paper_ms": pm[0] if pm else None,
                "paper_success": ps[0] if ps else None,
                "tasks": t.task.nunique(),
            }
        )
    pts_df = pd.DataFrame(pts)
    if not (len(pts_df) and pts_df.infer_ms.notna().any()):
        return "no data (no finished run of a plain training group)"
    return plots.scatter_success_time(
        pts_df[pts_df.infer_ms.notna()], fdir / "success_vs_time.png", _sub(agg.main_rows(df))
    )


def learning_curves(df: pd.DataFrame, _tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Success per evaluated epoch on the tasks of the paper's learning-curve figure (the
    curves group, else the main runs), or the first four tasks when none of them ran."""
    cg = df[(df.group == "curves")] if (df.group == "curves").any() else agg.main_rows(df)
    cur = agg.curves(cg)
    if not len(cur):
        return "no data (no finished run with evaluations)"
    named = [
        t for t in paper.LAYOUT.get("learning_curves", {}).get("tasks", []) if t in set(cur.task)
    ]
    keep = named or list(dict.fromkeys(cur.task))[:4]
    which = "the paper's learning-curve tasks that ran" if named else "the first 4"
    n = len(set(cur.task))
    more = f" Tasks: {which} ({len(keep)} of the {n})." if n > len(keep) else ""
    cur = cur.assign(method=cur.method.map(label))
    return plots.learning_curves(
        cur[cur.task.isin(keep)], fdir / "learning_curves.png", _sub(cg) + more
    )


def success_vs_demos(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Success against the number of demonstrations (the 'demos' group)."""
    demos = agg.sweep(tasks[tasks.group == "demos"], lambda r: r["overrides"].get("n_demos"))
    if not len(demos):
        return "no data (no finished run of a 'demos' group)"
    return plots.sweep_plot(
        demos.assign(method=demos.method.map(label)),
        "number of demonstrations",
        "Success vs number of demos",
        fdir / "success_vs_demos.png",
        _sub(df[df.group == "demos"]),
        logx=True,
    )


def success_vs_nfe(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Success against NFE (one-step methods) and against DDIM steps (DP3), each on its own
    axis: re-evaluations of the final weights."""
    panels = []
    for group, key, xlabel in (
        ("nfe", "nfe", "NFE (network evaluations per action chunk)"),
        ("ddim_steps", "ddim_steps", "DDIM steps (the diffusion sampler's)"),
    ):
        part = agg.sweep(tasks[tasks.group == group], lambda r, k=key: r["runtime"].get(k))
        if len(part):
            panels.append((part.assign(method=part.method.map(label)), xlabel))
    if not panels:
        return "no data (no re-evaluation of an 'nfe' or 'ddim_steps' group)"
    return plots.sweep_panels(
        panels,
        "Success vs sampling steps (final weights re-evaluated)",
        fdir / "success_vs_nfe.png",
        _sub(df[df.group.isin(["nfe", "ddim_steps"])]),
    )


def iqm(df: pd.DataFrame, _tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """IQM of top-5 success per method with its bootstrap interval."""
    main_cells = agg.main_rows(df)
    rows = agg.iqm_by_method(main_cells) if (main_cells.state == "done").any() else None
    if rows is None or not len(rows):
        return "no data (no finished run of a plain training group)"
    return plots.iqm_plot(
        rows.assign(method=rows.method.map(label)), fdir / "iqm.png", _sub(main_cells)
    )


# the groups a figure draws (a report whose experiment has none of them leaves it out)
FIGURE_GROUPS: dict[str, tuple[str, ...]] = {
    "success_vs_demos": ("demos",),
    "success_vs_nfe": ("nfe", "ddim_steps"),
}

FIGURES: dict[str, Figure] = {
    "success_vs_time": success_vs_time,
    "learning_curves": learning_curves,
    "success_vs_demos": success_vs_demos,
    "success_vs_nfe": success_vs_nfe,
    "iqm": iqm,
}
