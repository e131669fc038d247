"""The scaling report's tables: success at step budgets, the headline over the tasks every
method has reached, the step at which the reference reaches each other method, and how far
each run has got."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pandas as pd

from mp1bench.report.scaling.points import curves
from mp1bench.report.table_defs import label


def _near(cur: pd.DataFrame, budget: int) -> pd.Series:
    """Return which curve points lie within 10% of `budget` steps."""
    return (cur.step - budget).abs() <= 0.1 * budget


def _column(budget: int) -> str:
    return f"~{budget // 1000}k steps"


def budget_table(points: pd.DataFrame, methods: list[str], budgets: Sequence[int]) -> pd.DataFrame:
    """Return success (%) per task and method at each step budget: the evaluation whose step
    is nearest the budget (within 10%), "—" where no run has reached it yet; "*" marks a value
    from a run that is still part-way."""
    cur = curves(points, "step")
    rows = []
    for (group, task), g in cur.groupby(["group", "task"], sort=False):
        for method in methods:
            m = g[g.method == method]
            if m.empty:
                continue
            row: dict[str, Any] = {"group": group, "task": task, "method": label(method)}
            for b in budgets:
                near = m.iloc[(m.step - b).abs().argsort()[:1]]
                ok = len(near) and abs(float(near.step.iloc[0]) - b) <= 0.1 * b
                row[_column(b)] = (
                    f"{near['mean'].iloc[0]:.0f}" + ("*" if near.partial.iloc[0] else "")
                    if ok
                    else "—"
                )
            rows.append(row)
    return pd.DataFrame(rows)


def first_group(points: pd.DataFrame) -> str:
    return str(points.group.iloc[0]) if len(points) else "?"


def headline_table(
    points: pd.DataFrame, methods: list[str], budgets: Sequence[int]
) -> pd.DataFrame:
    """Return per method of the first group its mean success (%) at each step budget over the
    tasks every method has reached it on (a mean over other tasks would compare the tasks,
    not the methods): "(k of n tasks)" when that is not every task, "—" when no task is
    common yet; * if part-way."""
    first = points[points.group == first_group(points)]
    cur = curves(first, "step")
    n_tasks = first.task.nunique()
    shown = [m for m in methods if (cur.method == m).any()]
    rows: list[dict[str, Any]] = [{"Method": label(m)} for m in shown]
    for b in budgets:
        near = cur[cur.method.isin(shown) & _near(cur, b)]
        common = set.intersection(*(set(near.task[near.method == m]) for m in shown))
        for row, method in zip(rows, shown):
            m = near[(near.method == method) & near.task.isin(common)]
            if not common:
                row[_column(b)] = "—"
                continue
            text = f"{m['mean'].mean():.1f}" + ("*" if m.partial.any() else "")
            if len(common) < n_tasks:
                text += f" ({len(common)} of {n_tasks} tasks)"
            row[_column(b)] = text
    return pd.DataFrame(rows)


def _ahead_from(common: list[float], ahead: list[bool]) -> int | None:
    """Return the step from which the reference stays ahead at every later common step."""
    stays = None
    for i in range(len(common) - 1, -1, -1):
        if not ahead[i]:
            break
        stays = int(common[i])
    return stays


def reach_table(points: pd.DataFrame, reference: str, others: list[str]) -> pd.DataFrame:
    """Return per task and other method: the first evaluated step at which the reference's
    mean success is at least the other's (both evaluated there, one of them above 0), the step
    from which it stays so at every later common step, and the last common step."""
    cur = curves(points, "step")
    rows = []
    for (group, task), g in cur.groupby(["group", "task"], sort=False):
        ref = g[g.method == reference].set_index("step")["mean"]
        for other in others:
            oth = g[g.method == other].set_index("step")["mean"]
            common = sorted(set(ref.index) & set(oth.index))
            if not common:
                continue
            ahead = [ref[s] >= oth[s] and max(ref[s], oth[s]) > 0 for s in common]
            first = next((int(s) for s, a in zip(common, ahead) if a), None)
            stays, last = _ahead_from(common, ahead), int(common[-1])
            rows.append(
                {
                    "group": group,
                    "task": task,
                    "vs": label(other),
                    "first step reached": first if first is not None else f"not within {last:,}",
                    "ahead from step": stays if stays is not None else "—",
                    "last common step": last,
                    f"{label(reference)} there": f"{ref[last]:.0f}",
                    f"{label(other)} there": f"{oth[last]:.0f}",
                }
            )
    return pd.DataFrame(rows)


def progress_table(points: pd.DataFrame) -> pd.DataFrame:
    """Return per run: its state and evaluations recorded of those its config implies."""
    runs = points.drop_duplicates("run_id")
    last = points[points.step.notna()].groupby("run_id").step.max()
    return pd.DataFrame(
        {
            "group": runs.group,
            "method": runs.method.map(label),
            "task": runs.task,
            "seed": runs.seed,
            "run": runs.run_id,
            "state": runs.state,
            "evaluations": [f"{e}/{x}" for e, x in zip(runs.evaluated, runs.expected)],
            "last evaluated step": [
                f"{int(last[r]):,}" if r in last.index else "—" for r in runs.run_id
            ],
        }
    )
