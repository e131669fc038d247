"""The standard report (Table 1 and its groups beside the paper) as sections: the declared
tables (`table_defs.py`) and figures (`figure_defs.py`), those beside the paper
(`beside_paper.py`), a longer budget's comparison (`budgets.py`) and the rollout videos."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench.profiles import load_profile
from mp1bench.records import protocols
from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import plots
from mp1bench.report import sections as sec
from mp1bench.report import tables as tb
from mp1bench.report.budgets import budget_sections
from mp1bench.report.collect import collect
from mp1bench.report.figure_defs import FIGURE_GROUPS, FIGURES
from mp1bench.report.job import ReportJob
from mp1bench.report.table_defs import TABLES, dedup, label, main_tasks

LINKED = {"per_task": "(method, task, variant)"}  # too long for REPORT.md: linked, by row


def standard_sections(job: ReportJob) -> list[sec.Section]:
    """Return the standard report's sections, its figures drawn into `job.out_dir`."""
    exp = job.exp
    df = collect(job.experiment, job.root, job.profile, job.seeds)
    df.attrs["reference"] = exp.get("reference")  # the method tables test improvement of
    tasks = agg.per_task(df)
    main = dedup(main_tasks(tasks))
    points, corr = bp.ours_vs_paper(main)
    out = [sec.CsvFile("tables/cells.csv", tasks), *_header(exp, df, main, corr)]
    out += _tables(df, tasks, job.root, exp.get("reference"))
    out += _figures(df, tasks, points, corr, job.out_dir / "figures")
    compare = load_profile(job.profile).compare_with if job.profile else ""
    if compare:  # a longer budget of another profile: the two side by side, top-5 vs final
        out += budget_sections(df, job, compare, job.out_dir / "figures")
    head = bp.headline_table(main)
    if len(head):  # what the README shows (scripts/readme_results.py)
        prov = agg.provenance(agg.main_rows(df))
        caption = tb.caption_of("Headline: mean success per method", prov)
        out.append(sec.Table("headline", head, caption))
    return out + _videos(df, job.out_dir)


def _header(exp: dict[str, Any], df: pd.DataFrame, main: pd.DataFrame, corr: dict) -> list:
    """Return the title, provenance, summary and the notes on the report's statistics
    (`main`: the per-task rows of the main grid, one per cell)."""
    name = exp["name"]
    notes = tuple(f"note: {n}" for n in exp.get("notes", []))
    return [
        *sec.title(f"Report: {name}", tb.caption_of(f"Experiment {name}", agg.provenance(df))),
        sec.Heading("Summary"),
        sec.Bullets(tuple(bp.summary_items(df, main, exp.get("reference"), corr))),
        sec.Bullets(
            (
                *notes,
                f"std: population std over seeds (ddof={protocols.DEFAULT_DDOF}); the paper "
                "does not say which std it reports (ddof=1 would be 1.22x larger with 3 seeds).",
                "score per run: mean of the 5 best evaluation success rates (all when fewer "
                "than 5); NFE / DDIM sweeps are one re-evaluation of the final checkpoint.",
                f"missing cells: {int((df.state == 'missing').sum())} of {len(df)} grid cells "
                "(shown as '— missing', never dropped).",
            )
        ),
    ]


def _beside(
    df: pd.DataFrame, tasks: pd.DataFrame, root: Path, reference: str | None
) -> dict[str, tuple[pd.DataFrame, str, str]]:
    """Return the tables that set the runs beside the paper (see beside_paper.py);
    `reference` is the experiment's reference method (improvement is of it over the others)."""
    out: dict[str, tuple[pd.DataFrame, str, str]] = {}
    if (agg.main_rows(df).state == "done").any():
        out["suite_iqm"] = (
            bp.suite_table(agg.main_rows(df), reference),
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


def _tables(
    df: pd.DataFrame, tasks: pd.DataFrame, root: Path, reference: str | None
) -> list[sec.Section]:
    """Return every declared table and those beside the paper."""
    prov = agg.provenance(df)
    # an experiment's report holds its own tables: a group table of a group it lacks is left
    # out, and one whose every cell is missing is one line that says so
    own = [t for t in TABLES if t.cells != "group" or (df.group == t.name).any()]
    made = {t.name: (t.build(df, tasks), t.title, t.caption, t.provenance_cells(df)) for t in own}
    for tname, (table, title, extra) in _beside(df, tasks, root, reference).items():
        made[tname] = (table, title, extra, df)
    out: list[sec.Section] = [sec.Heading("Tables")]
    for tname, (table, title, extra, cells) in made.items():
        if len(cells) and (cells.state == "missing").all():
            out += sec.not_done(title, len(cells))
            continue
        caption = tb.caption_of(title, agg.provenance(cells) if len(cells) else prov, extra)
        linked = LINKED.get(tname, "")
        out.append(sec.Table(tname, table, caption, title, files=True, linked=linked))
    return out


def _figures(
    df: pd.DataFrame, tasks: pd.DataFrame, points: pd.DataFrame, corr: dict, fdir: Path
) -> list[sec.Section]:
    """Draw every declared figure and ours against the paper; return their sections."""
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
    return [sec.Heading("Figures"), *(sec.Figure(n, res) for n, res in figures.items())]


def _videos(df: pd.DataFrame, out_dir: Path) -> list[sec.Section]:
    """Return the links to the final evaluation's rollout videos (none: no section)."""
    rows = df[df.videos.map(lambda v: isinstance(v, list) and len(v) > 0)]
    if rows.empty:
        return []
    items = []
    for _, r in rows.drop_duplicates("run_id").iterrows():
        links = ", ".join(f"[{Path(v).stem}]({os.path.relpath(v, out_dir)})" for v in r.videos)
        items.append(f"{label(r.method)} on {r.task}, seed {r.seed}: {links}")
    return [sec.Heading("Rollout videos (final evaluation)"), sec.Bullets(tuple(items))]
