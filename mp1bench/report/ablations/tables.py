"""The ablations report's own tables: the paired comparisons, a two-variant group's per-task
difference beside the paper's, and success per number of demos."""

from __future__ import annotations

import math

import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import paper
from mp1bench.report import tables as tb
from mp1bench.report.ablations.compare import Comparison, pm, poi_text
from mp1bench.report.ablations.plan import ordered
from mp1bench.report.table_defs import label

COMPARISON_COLUMNS = [
    "Comparison (X − Y)",
    "Tasks",
    "Tasks X higher / lower",
    "Mean difference, points [95% CI]",
    "P(X > Y)",
    "The paper says",
    "Verdict",
]


def comparison_table(comps: list[Comparison]) -> pd.DataFrame:
    """Return one row per comparison: tasks, mean difference [CI], P(X > Y), claim, verdict."""
    rows = [
        (c.name, len(c.tasks), c.higher if c.tasks else "—", pm(c), poi_text(c),
         c.claim or "—", c.verdict())
        for c in comps
    ]  # fmt: skip
    return pd.DataFrame(
        [dict(zip(COMPARISON_COLUMNS, r)) for r in rows], columns=COMPARISON_COLUMNS
    )


def prints_both(group: str, x: str, y: str) -> bool:
    """Return whether the paper's table of `group` has a row for variant x and one for y."""
    rows = paper.ABLATION_ROWS.get(group, {})
    return x in rows and y in rows


def paper_task_difference(group: str, x: str, y: str, task: str) -> float | None:
    """Return the paper's row of variant x minus that of y on `task` where its table of
    `group` prints both (layout.toml's rows), else None."""
    if not prints_both(group, x, y):
        return None
    rows = paper.ABLATION_ROWS[group]
    a = paper.paper_value(group, rows[x], task)
    b = paper.paper_value(group, rows[y], task)
    return a[0] - b[0] if a and b else None


def per_task_difference(tasks: pd.DataFrame, group: str, x: str, y: str) -> pd.DataFrame:
    """Return per task of a two-variant group: X, Y and X − Y (seed means, %) and the paper's
    difference where it prints both rows (the dispersive table)."""
    g = tasks[tasks.group == group]
    rows = []
    for task in dict.fromkeys(g.task):
        a, b = g[(g.task == task) & (g.variant == x)], g[(g.task == task) & (g.variant == y)]
        va = float(a.iloc[0]["mean"]) if len(a) and a.iloc[0]["n_done"] else math.nan
        vb = float(b.iloc[0]["mean"]) if len(b) and b.iloc[0]["n_done"] else math.nan
        pdiff = paper_task_difference(group, x, y, task)
        rows.append(
            {
                "Task": task,
                x: tb.fmt_pm(va, None),
                y: tb.fmt_pm(vb, None),
                f"{x} − {y}": "—" if math.isnan(va - vb) else f"{va - vb:+.1f}",
                "Paper's difference": "—" if pdiff is None else f"{pdiff:+.1f}",
            }
        )
    return pd.DataFrame(rows)


def demos_table(tasks: pd.DataFrame) -> pd.DataFrame:
    """Return success (%) per (method, number of demos): each task's seed mean and the mean
    over tasks."""
    g = tasks[tasks.group == "demos"]
    columns = list(dict.fromkeys(g.task))
    rows = []
    for method in dict.fromkeys(g.method):
        for v in ordered(tasks, "demos"):
            cell = g[(g.method == method) & (g.variant == v)]
            ours = agg.reduce_columns(
                {**{c: cell[cell.task == c] for c in columns}, "average": cell},
                counts={"average": len(columns)},
            )
            row = {"Method": label(method), "Demos": v.split("=")[-1]}
            row.update({c: tb.cell(ours[c], None) for c in columns})
            row["Average"] = tb.cell(ours["average"], None)
            rows.append(row)
    return pd.DataFrame(rows)
