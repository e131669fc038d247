"""The ablations report as sections: a summary with one line per declared comparison, the
paired comparisons, the groups' tables beside the paper, and the figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import sections as sec
from mp1bench.report import tables as tb
from mp1bench.report.ablations.compare import MIN_TASKS, Comparison, pm, poi_text
from mp1bench.report.ablations.figures import Paired, paired_differences
from mp1bench.report.ablations.flow import flow_figure, flow_reading
from mp1bench.report.ablations.plan import comparisons, declared
from mp1bench.report.ablations.tables import (
    comparison_table,
    demos_table,
    paper_task_difference,
    per_task_difference,
    prints_both,
)
from mp1bench.report.collect import collect
from mp1bench.report.figure_defs import success_vs_demos, success_vs_nfe
from mp1bench.report.job import ReportJob
from mp1bench.report.table_defs import TABLES

COMPARISONS_CAPTION = (
    f"Student-t 95% interval of the mean of the per-task differences (none under {MIN_TASKS} "
    "tasks); P(X > Y) is the probability that a run of X beats one of Y on a task (ties one "
    "half), averaged over tasks, its interval from 2000 resamplings of the seeds within tasks "
    "(two seeds or more) or of the tasks (one seed, 5 tasks or more)"
)
DEMOS_CAPTION = (
    "the paper's figure prints no numbers in its source (an empty \\includegraphics); its "
    "text: success rises with the number of demos, and the paper's method beats the other, "
    "most with few demos"
)


def ablations_sections(job: ReportJob) -> list[sec.Section]:
    """Return the ablations report's sections, its figures drawn into `job.out_dir`."""
    exp = job.exp
    df = collect(job.experiment, job.root, job.profile, job.seeds)
    tasks = agg.per_task(df)
    specs = declared(exp)
    comps = comparisons(df, exp.get("reference"), specs)
    prov = agg.provenance(df)
    summary = summary_items(df, comps)
    notes = tuple(f"note: {n}" for n in exp.get("notes", []))
    bullets = "\n".join(f"- {item}" for item in summary).strip() + "\n"
    return [
        sec.CsvFile("tables/cells.csv", tasks),
        *sec.title(f"Report: {exp['name']}", tb.caption_of(f"Experiment {exp['name']}", prov)),
        sec.Heading("Summary"),
        sec.Bullets(tuple(summary)),
        sec.Bullets(notes),
        sec.TextFile("tables/summary.md", bullets),  # what the README shows
        sec.Heading("Tables"),
        *_tables(df, tasks, comps, specs),
        sec.Heading("Figures"),
        *_figures(df, tasks, comps, job.out_dir / "figures"),
    ]


def summary_items(df: pd.DataFrame, comps: list[Comparison]) -> list[str]:
    """Return the report's opening summary, one item per comparison (computed from the runs),
    between what ran and how sure it is."""
    trained = df[df.runtime.map(lambda r: not r)]
    done = trained[trained.state == "done"]
    seeds = sorted(set(done.seed))
    eps = ", ".join(map(str, sorted(set(done.eval_episodes.dropna().astype(int))))) or "-"
    items = [
        f"Runs: {len(done)} of {len(trained)} training cells done (seeds {seeds or '-'}, "
        f"{eps} episodes per evaluation); each group's default variant is the plain training "
        "run, shared with Table 1.",
    ]
    prov = agg.provenance(done) if len(done) else {"profiles": [], "epochs": []}
    if any(tb.is_reduced(p) for p in prov["profiles"]):
        items.append(
            f"Scale: the {', '.join(map(str, prov['profiles']))} profile trains "
            f"{', '.join(map(str, prov['epochs']))} epochs, a fraction of the paper's, and the "
            "scaling report (`make scaling`) finds MP1 still improving well past the cpu "
            "profile's budget. An effect measured here is one early in training, which the "
            "paper's converged runs need not share."
        )
    items += [_item(c) for c in comps if c.shape != "methods"]
    items += _methods_item([c for c in comps if c.shape == "methods" and c.tasks])
    if not comps:
        items.append("No ablation group has runs yet.")
    return [
        *items,
        f"How sure: {'one seed' if len(seeds) <= 1 else f'{len(seeds)} seeds'}, {eps} episodes "
        "per evaluation. Intervals are Student-t 95% over the tasks (a bootstrap of 5 to 10 "
        "tasks is too narrow); one that includes 0 leaves the ablation unsettled here, and the "
        "verdict says so rather than read the sign of a mean. A verdict judges a claim's "
        "direction; whether the paper's own difference lies inside the interval is said "
        "beside it.",
    ]


def _item(c: Comparison) -> str:
    """Return the summary's item on one comparison (one with readings: which it supports)."""
    if c.readings:
        return f"Flow ratio: {flow_reading(c)}"
    if not c.tasks:
        return f"{c.name}: no task has runs of both yet."
    return (
        f"{c.name}: {pm(c)} points over {len(c.tasks)} tasks (X higher / lower on {c.higher}), "
        f"P(X > Y) {poi_text(c)}. The paper: {c.claim or 'no such ablation'}. "
        f"Verdict: {c.verdict()}."
    )


def _methods_item(gaps: list[Comparison]) -> list[str]:
    """Return the summary's item on one method against another at each number of demos."""
    if not gaps:
        return []
    counts = [c.name.split(":")[0].split("=")[-1] for c in gaps]
    text = ", ".join(f"{n} demos {pm(c)}" for n, c in zip(counts, gaps))
    verdicts = [c.verdict() for c in gaps]
    said = (
        f"{verdicts[0]} at every number of demos"
        if len(set(verdicts)) == 1
        else "; ".join(f"{n} demos: {v}" for n, v in zip(counts, verdicts))
    )
    return [
        f"Demos, {gaps[0].name.split(': ')[1]} at each number of demos: {text} points. "
        f"The paper: {gaps[0].claim}. Verdict: {said}."
    ]


class _Part(NamedTuple):
    """One table of the report: its file name, layout, title, caption text, the cells its
    provenance counts (none: every cell), and lines shown under it."""

    name: str
    table: pd.DataFrame
    title: str
    caption: str
    cells: pd.DataFrame
    after: tuple[str, ...] = ()


def _tables(
    df: pd.DataFrame, tasks: pd.DataFrame, comps: list[Comparison], specs: list[dict[str, Any]]
) -> list[sec.Section]:
    """Return the report's tables, those of groups the experiment lacks left out."""
    has = set(df.group)
    title = "Paired comparisons: X − Y per task, averaged over the tasks both have"
    parts = [_Part("comparisons", comparison_table(comps), title, COMPARISONS_CAPTION, df.iloc[:0])]
    for t in (t for t in TABLES if t.cells == "group" and t.name in has):
        read = [flow_reading(c) for c in comps if c.readings and c.group == t.name]
        after = (read[0], "") if read else ()  # the sentence on which reading the runs support
        table = t.build(df, tasks)
        parts.append(_Part(t.name, table, t.title, t.caption, df[df.group == t.name], after))
    titles = {t.name: t.title.split(" (")[0] for t in TABLES}  # "Ablation: dispersive loss"
    pairs = {s["group"]: (s["x"], s["y"]) for s in specs if s["shape"] == "pair"}
    for group, (x, y) in ((g, xy) for g, xy in pairs.items() if g in has):
        table = per_task_difference(tasks, group, x, y)
        extra = "seed means; the paper's difference is of its two printed rows"
        title = f"{titles.get(group, group)}: per-task difference"
        parts.append(_Part(f"{group}_per_task", table, title, extra, df[df.group == group]))
    if "demos" in has:
        title = "Ablation: number of demos (success %)"
        parts.append(
            _Part("demos", demos_table(tasks), title, DEMOS_CAPTION, df[df.group == "demos"])
        )
    if len(nfe := bp.nfe_table(tasks)):
        title = "Success (%) vs NFE / DDIM steps: re-evaluations of the Table 1 weights"
        extra = "mean over tasks of one re-evaluation of each run's final weights"
        parts.append(_Part("nfe_ddim", nfe, title, extra, df[df.group.isin(["nfe", "ddim_steps"])]))
    return [s for part in parts for s in _table(df, part)]


def _table(df: pd.DataFrame, part: _Part) -> list[sec.Section]:
    """Return one table's sections: the table, or one line when its every cell is missing."""
    if len(part.cells) and (part.cells.state == "missing").all():
        return sec.not_done(part.title, len(part.cells))
    prov = agg.provenance(part.cells if len(part.cells) else df)
    caption = tb.caption_of(part.title, prov, part.caption)
    return [sec.Table(part.name, part.table, caption, part.title, part.after, files=True)]


def _figures(
    df: pd.DataFrame, tasks: pd.DataFrame, comps: list[Comparison], fdir: Path
) -> list[sec.Section]:
    """Draw the report's figures into `fdir`; return their sections."""
    prov = tb.caption_of("", agg.provenance(df))
    figures = {
        "paired differences": _paired_figure(comps, tasks, prov, fdir),
        "flow ratio": flow_figure(df, tasks, fdir),
        "success vs demos": success_vs_demos(df, tasks, fdir),
        "success vs NFE / DDIM steps": success_vs_nfe(df, tasks, fdir),
    }
    return [sec.Figure(name, result) for name, result in figures.items()]


def _paired_figure(
    comps: list[Comparison], tasks: pd.DataFrame, prov: str, fdir: Path
) -> Path | str:
    """Draw the per-task differences of the trained two-variant comparisons, each group's
    tasks in the experiment file's order, the paper's beside where it prints them."""
    shown = [c for c in comps if c.tasks and c.shape in ("pair", "ends")]
    if not shown:
        return "no data (no task has runs of both variants)"
    panels = []
    for c in shown:
        rank = {t: i for i, t in enumerate(dict.fromkeys(tasks[tasks.group == c.group].task))}
        at = sorted(range(len(c.tasks)), key=lambda i: (rank.get(c.tasks[i], len(rank)), i))
        theirs = [paper_task_difference(c.group, *c.variants, c.tasks[i]) for i in at]
        panels.append(
            Paired(c.name, [c.tasks[i] for i in at], [c.diffs[i] for i in at], c.mean,
                         c.lo, c.hi, theirs if prints_both(c.group, *c.variants) else ())
        )  # fmt: skip
    return paired_differences(
        panels,
        "Per-task differences (points) and their mean with a 95% interval over tasks",
        fdir / "paired.png",
        prov,
    )
