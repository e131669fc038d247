"""The scaling report as sections: the answer, success against training steps and training
time per group, and the budget, reach and progress tables."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from mp1bench.report import sections as sec
from mp1bench.report.job import ReportJob
from mp1bench.report.scaling.answer import join, summary_paragraphs
from mp1bench.report.scaling.declared import Declared
from mp1bench.report.scaling.figures import scaling_curves
from mp1bench.report.scaling.points import curve_by_seed_mean, eval_points, training_clock
from mp1bench.report.scaling.tables import (
    budget_table,
    first_group,
    headline_table,
    progress_table,
    reach_table,
)
from mp1bench.report.table_defs import label


def scaling_sections(job: ReportJob) -> list[sec.Section]:
    """Return the scaling report's sections, its figures drawn into `job.out_dir`."""
    exp, declared = job.exp, Declared.of(job.exp)
    points = eval_points(job.experiment, job.root, job.profile, job.seeds)
    methods = list(dict.fromkeys(points.method))
    reference = exp.get("reference") or methods[0]
    others = [m for m in methods if m != reference]
    baseline = exp.get("baseline") or (others[0] if others else reference)
    prov = _provenance(points)
    answer = summary_paragraphs(points, reference, baseline, declared.early)
    notes = tuple(f"note: {n}" for n in exp.get("notes", []))
    head = headline_table(points, [reference, *others], declared.budgets)
    caption = (
        f"Mean success over the {first_group(points)} tasks that every method has reached "
        f"each budget on. {prov}"
    )
    return [
        sec.CsvFile("tables/evaluations.csv", points),
        *sec.title(f"Report: {exp['name']}", prov),
        *(sec.Paragraph(p) for p in answer),
        sec.TextFile("tables/summary.md", "\n\n".join(answer).strip() + "\n"),  # the README's
        sec.Bullets((*notes, *_method_notes(points))),
        sec.Heading("Figures"),
        *_figures(points, methods, declared, prov, job.out_dir / "figures"),
        *([sec.Table("headline", head, caption)] if len(head) else []),  # the README's
        sec.Heading("Tables"),
        *_tables(points, reference, others, declared),
        sec.Paragraph("Every evaluation of every run: `tables/evaluations.csv`."),
    ]


def _method_notes(points: pd.DataFrame) -> tuple[str, ...]:
    return (
        "every evaluation a run has recorded is drawn, finished or not: a part-way run "
        "(still training, or stopped) is drawn dashed and its table values carry a *;",
        "bands: 95% Wilson interval of the episodes for one seed, t interval over seeds for more.",
        f"{training_clock(points)[2]}.",
    )


def _figures(
    points: pd.DataFrame, methods: list[str], declared: Declared, prov: str, fdir: Path
) -> list[sec.Section]:
    """Draw each group's success against training steps and against training time."""
    out: list[sec.Section] = []
    early = declared.early
    for group in dict.fromkeys(points.group):
        g = points[points.group == group]
        clock, clock_label, _ = training_clock(g)
        cur = curve_by_seed_mean(g, clock)
        panels = list(dict.fromkeys(g.task))  # the experiment file's order (the paper's)
        if cur.empty:
            out.append(sec.Figure(group, "no evaluation recorded yet"))
            continue
        steps = scaling_curves(
            cur, "step", "training steps (log)", fdir / f"{group}_steps.png", prov, label,
            budget=(early.steps, f"{early.profile} profile's steps"), order=methods,
            xlim=declared.steps_axis, panels=panels,
        )  # fmt: skip
        hours = cur.dropna(subset=["train_s"]).assign(train_h=lambda d: d.train_s / 3600)
        secs = scaling_curves(
            hours, "train_h", clock_label, fdir / f"{group}_time.png", prov, label,
            order=methods, panels=panels,
        )  # fmt: skip
        out += [
            sec.Figure(f"{group}: success against training steps", steps, f"{group} steps"),
            sec.Figure(f"{group}: success against training time", secs, f"{group} time"),
        ]
    return out


def _tables(
    points: pd.DataFrame, reference: str, others: list[str], declared: Declared
) -> list[sec.Section]:
    """Return the budget, reach and progress tables (the progress one shows started runs)."""
    ref, budgets = label(reference), declared.budgets
    steps = _listed([f"{b // 1000}k" for b in budgets])
    tables = [
        ("budgets", budget_table(points, [reference, *others], budgets),
         f"Success (%) at about {steps} training steps",
         "mean over seeds of the evaluation nearest each budget; * a part-way run; — not "
         "reached yet"),
        ("reach", reach_table(points, reference, others),
         f"First evaluated step at which {ref} reaches each method",
         f"{ref}'s mean success at least the other's at the same step, one of them above 0"),
        ("progress", progress_table(points), "Runs and how far each has got",
         "evaluations recorded of those the run's train config implies"),
    ]  # fmt: skip
    out: list[sec.Section] = []
    for name, table, title, extra in tables:
        caption = f"{title}. {extra}; profile {_profiles(points)}, a reduced scale"
        if table.empty:
            out += [
                sec.Heading(title, 3),
                sec.Paragraph("no data yet (no evaluation of both methods)"),
            ]
        elif name == "progress":  # the started runs here, every run in its own file
            started, more = (
                table[table.state != "pending"],
                f"All {len(table)} runs: `tables/progress.md`.",
            )
            out.append(sec.Table(name, table, caption, title, (more,), shown=started,
                                 shown_caption=caption + "; started runs"))  # fmt: skip
        else:
            out.append(sec.Table(name, table, caption, title))
    return out


def _provenance(points: pd.DataFrame) -> str:
    """Return the line that says how the numbers were obtained."""
    runs = points.drop_duplicates("run_id")
    done = int((runs.state == "done").sum())
    part = int(((runs.state != "done") & (runs.evaluated > 0)).sum())
    evaluated = points[points.step.notna()]
    return (
        f"Profile {_profiles(points)} (a reduced scale: not comparable to the paper's "
        f"numbers), epochs 0 to {join(points.epochs)}; {len(runs)} training runs in the grid: "
        f"{done} finished, {part} part-way, {len(runs) - done - part} not started; seeds with "
        f"evaluations {join(evaluated.seed)}; {join(evaluated.n)} episodes per evaluation."
    )


def _profiles(points: pd.DataFrame) -> str:
    return ", ".join(sorted({str(v) for v in points.profile.dropna()})) or "?"


def _listed(items: list[str]) -> str:
    """Return "a, b and c"."""
    return " and ".join([", ".join(items[:-1]), items[-1]]) if len(items) > 1 else "".join(items)
