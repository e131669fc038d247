"""The parts of a report that set the harness's numbers beside the paper's: robust statistics
per suite, the NFE / DDIM-step table, ours-against-paper per task and column with the rank
correlation of task difficulty, the dedicated latency run beside the paper's RTX 4090 numbers,
and the summary on top."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sps

from mp1bench.report import aggregate as agg
from mp1bench.report import paper, stats

DIFFICULTY_RANK = {g: i for i, g in enumerate(paper.GROUP_COLUMNS)}  # easiest first


def label(method: str) -> str:
    """Return the paper's name of a method (its registry name when the paper has none)."""
    return paper.METHOD_LABELS.get(method, method)


_label = label


def _interval(mat: np.ndarray, fn: Any, seed: int) -> tuple[float, float, float, str]:
    """Return (point, lo, hi, how) of `fn` over a task x seed matrix: the stratified bootstrap
    when some task has two seeds, else the bootstrap over tasks (one seed per task)."""
    seeds = int(np.max(np.sum(~np.isnan(mat), axis=1)))
    if seeds >= 2:
        return (*stats.stratified_bootstrap_ci(mat, fn, seed=seed), "stratified bootstrap")
    return (*stats.task_bootstrap_ci(mat, fn, seed=seed), "bootstrap over tasks")


def suite_table(main_cells: pd.DataFrame, reference: str | None, seed: int = 0) -> pd.DataFrame:
    """Return per suite (all, then each) and method the IQM of top-5 success with its 95%
    interval, and P(reference > method) over the tasks both have, with its interval."""
    done = main_cells[main_cells.state == "done"]
    rows = []
    for suite in ["all", *sorted(set(done.suite.dropna()))]:
        cells = done if suite == "all" else done[done.suite == suite]
        for method, mc in cells.groupby("method", sort=False):
            mat = agg.score_matrix(mc)
            mat = mat[~np.all(np.isnan(mat), axis=1)]
            point, lo, hi, how = _interval(mat, stats.iqm, seed)
            rows.append(
                {
                    "Suite": suite,
                    "Method": _label(method),
                    "Tasks": mat.shape[0],
                    "Runs": int(np.sum(~np.isnan(mat))),
                    "IQM %": f"{100 * point:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]",
                    f"P({_label(reference or '-')} > method)": (
                        _poi(cells, reference, method, seed) if reference else "—"
                    ),
                    "Interval": how,
                }
            )
    return pd.DataFrame(rows)


def _poi(cells: pd.DataFrame, x: str, y: str, seed: int) -> str:
    if x == y:
        return "—"
    common = sorted(set(cells[cells.method == x].task) & set(cells[cells.method == y].task))
    if not common:
        return "no common task"
    mx = agg.score_matrix(cells[(cells.method == x) & cells.task.isin(common)])
    my = agg.score_matrix(cells[(cells.method == y) & cells.task.isin(common)])
    one = max(np.sum(~np.isnan(mx), axis=1).max(), np.sum(~np.isnan(my), axis=1).max()) < 2
    fn = stats.task_bootstrap_poi if one else stats.probability_of_improvement
    p, lo, hi = fn(mx, my, seed=seed)
    return f"{p:.2f} [{lo:.2f}, {hi:.2f}] ({len(common)} tasks)"


def nfe_table(tasks: pd.DataFrame) -> pd.DataFrame:
    """Return per method (DP3: DDIM steps) the success (%) at each NFE of the inference-only
    variants: mean over tasks of the re-evaluation of the final weights, [k tasks]."""
    sub = tasks[tasks.group.isin(["nfe", "ddim_steps"]) & (tasks.n_done > 0)]
    if sub.empty:
        return pd.DataFrame()
    rows = []
    for (group, method), g in sub.groupby(["group", "method"], sort=False):
        row: dict[str, Any] = {"Method": _label(method) + (" (DDIM steps)" * (group != "nfe"))}
        key = "nfe" if group == "nfe" else "ddim_steps"
        xs = g.runtime.map(lambda r, k=key: r.get(k))
        for x in sorted(set(xs.dropna())):
            cell = g[xs == x]
            row[f"{int(x)}"] = f"{cell['mean'].mean():.1f} [{len(cell)} tasks]"
        rows.append(row)
    table = pd.DataFrame(rows)
    steps = sorted((c for c in table.columns if c != "Method"), key=int)
    return table[["Method", *steps]].fillna("—")


def ours_vs_paper(main: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float]]:
    """Return (points, correlations): one point per method and column where the paper gives
    a number (its one-task columns and its difficulty groups, layout.toml), ours the
    mean over our done tasks of that column; and the Spearman rank correlations of (a) ours
    against the paper's over those points and (b) our per-task success (mean over methods)
    against the paper's difficulty group of each task in a group (easiest 0, ...; a
    negative rho means harder groups are harder here too). A point's `tasks` counts the
    done tasks its mean is over and `of` the tasks the column has in the grid."""
    done = main[main.n_done > 0]
    sizes = main.groupby("difficulty").task.nunique()
    pts = []
    for method, t in done.groupby("method", sort=False):
        for col in (*paper.TASK_COLUMNS, *paper.GROUP_COLUMNS):
            ref = paper.paper_value("table1", method, col)
            is_task = col in paper.TASK_COLUMNS
            cell = t[t.task == col] if is_task else t[t.difficulty == col]
            if ref is None or cell.empty:
                continue
            pts.append(
                {
                    "method": _label(method),
                    "column": col,
                    "kind": "task" if is_task else "group",
                    "ours": float(cell["mean"].mean()),
                    "paper": ref[0],
                    "tasks": len(cell),
                    "of": 1 if is_task else int(sizes[col]),
                }
            )
    cols = ["method", "column", "kind", "ours", "paper", "tasks", "of"]
    points = pd.DataFrame(pts, columns=cols)
    corr: dict[str, float] = {}
    if len(points) >= 5:  # a rank correlation of fewer points says next to nothing
        corr["ours_vs_paper_rho"] = float(sps.spearmanr(points.ours, points.paper).statistic)
    mw = done[done.difficulty.isin(DIFFICULTY_RANK)]
    per_task = mw.groupby("task").agg(mean=("mean", "mean"), difficulty=("difficulty", "first"))
    if per_task.difficulty.nunique() >= 2 and len(per_task) >= 5:
        rank = per_task.difficulty.map(DIFFICULTY_RANK)
        corr["difficulty_rho"] = float(sps.spearmanr(per_task["mean"], rank).statistic)
        corr["difficulty_tasks"] = float(len(per_task))
    return points, corr


def latency_table(results_root: Path) -> tuple[pd.DataFrame, str]:
    """Return (table, source) of the dedicated `mp1bench latency` run saved under
    <results>/latency/ (cpu size preferred), beside the paper's RTX 4090 average; an empty
    table when no such run was saved."""
    found = sorted((results_root / "latency").glob("*.json"))
    if not found:
        return pd.DataFrame(), ""
    path = next((p for p in found if p.stem.endswith("_cpu")), found[0])
    rows = json.loads(path.read_text())
    out = []
    for r in rows:
        p = paper.paper_value("inference", r["method"], "average")
        out.append(
            {
                "Method": _label(r["method"]),
                "NFE": r.get("nfe"),
                "Size": r.get("size"),
                "Ours ms per chunk (median [IQR])": f"{r['median_ms']:.1f} [{r['iqr_ms']:.1f}]",
                "Paper ms (RTX 4090, paper size)": f"{p[0]:.1f} ± {p[1]:.1f}" if p else "—",
            }
        )
    dev = rows[0].get("device_name", rows[0].get("device", "")) if rows else ""
    return pd.DataFrame(out), f"{path.name}: {dev}, batch {rows[0].get('batch', 1)}"


def _shared_tasks(have: pd.DataFrame) -> tuple[pd.Series, set[str]]:
    """Return each method's set of tasks with a finished run (`have`: rows of such cells)
    and the tasks every method has."""
    tasks = have.groupby("method")["task"].agg(set)
    return tasks, set.intersection(*tasks)


def _order_items(main: pd.DataFrame) -> list[str]:
    """Return the summary's items on how the methods rank here (over the tasks every method
    has, so that no method's mean holds tasks another's lacks) and in the paper."""
    have = main[main.n_done > 0]
    if not len(have):
        return []
    tasks, common = _shared_tasks(have)
    ours = (
        have[have.task.isin(common)].groupby("method")["mean"].mean().sort_values(ascending=False)
    )
    extra = len(set.union(*tasks) - common)
    partial = bool(extra) or len(common) < main.task.nunique()
    left_out = (
        f"; {extra} task{'s' if extra > 1 else ''} that not every method has yet "
        f"{'are' if extra > 1 else 'is'} left out"
        if extra
        else ""
    )
    if not len(ours):
        return [f"No task has a number for every method yet{left_out}."]
    order = ", ".join(f"{_label(m)} {v:.1f}" for m, v in ours.items())
    theirs = {m: paper.paper_value("table1", m, "average") for m in ours.index}
    ranked = sorted((m for m in theirs if theirs[m]), key=lambda m: -theirs[m][0])
    return [
        f"Mean success over the {len(common)} tasks every method has (%): {order}{left_out}.",
        "The paper's order of these methods (37-task average): "
        + ", ".join(f"{_label(m)} {theirs[m][0]:.1f}" for m in ranked)
        + f". Here the order is {'the same' if list(ours.index) == ranked else 'different'}"
        + (" (over the tasks done so far)." if partial else "."),
    ]


def headline_table(main: pd.DataFrame) -> pd.DataFrame:
    """Return the report's headline: per method its mean success over the tasks every method
    has, beside the paper's 37-task average (what the README shows). While some method lacks
    tasks another has (a campaign under way), each method's mean over its own tasks and their
    number follow, so a method that is done keeps its full number in view."""
    have = main[main.n_done > 0]
    if not len(have):
        return pd.DataFrame()
    tasks, common = _shared_tasks(have)
    ours = have[have.task.isin(common)].groupby("method")["mean"].mean()
    own = have.groupby("method")["mean"].mean()
    uneven = any(t != common for t in tasks)
    rows = []
    for method in sorted(tasks.index, key=lambda m: (-ours.get(m, -1.0), -own[m])):
        theirs = paper.paper_value("table1", method, "average")
        row = {"Method": _label(method)}
        shared = "the {} tasks every method has" if uneven else "{} tasks"
        row[f"ours: mean over {shared.format(len(common))} (%)"] = (
            f"{ours[method]:.1f}" if method in ours.index else "—"
        )
        if uneven:
            row["ours: mean over the tasks it has (%)"] = f"{own[method]:.1f}"
            row["its tasks"] = len(tasks[method])
        row["paper: 37-task average (%)"] = f"{theirs[0]:.1f}" if theirs else "—"
        rows.append(row)
    return pd.DataFrame(rows)


def _correlation_items(corr: dict[str, float]) -> list[str]:
    """Return the summary's items on the rank correlations with the paper."""
    lines = []
    if "difficulty_rho" in corr:
        lines.append(
            f"Task difficulty: Spearman rho {corr['difficulty_rho']:.2f} between our per-task "
            f"success and the paper's difficulty group over {int(corr['difficulty_tasks'])} "
            "Meta-World tasks (negative: the paper's harder groups are harder here too)."
        )
    if "ours_vs_paper_rho" in corr:
        lines.append(
            f"Ours against the paper's per column (Adroit tasks, Meta-World groups): Spearman "
            f"rho {corr['ours_vs_paper_rho']:.2f}."
        )
    return lines


def summary_items(
    df: pd.DataFrame, main: pd.DataFrame, reference: str | None, corr: dict[str, float]
) -> list[str]:
    """Return the report's opening summary, one item each: what was run, how the methods rank
    here and in the paper, how sure one can be, and what is missing (computed, so it never
    goes stale)."""
    done = df[(df.state == "done") & df.runtime.map(lambda r: not r)]
    seeds = sorted(set(done.seed))
    eps = sorted(set(done.eval_episodes.dropna().astype(int)))
    n_total = int((df.runtime.map(lambda r: not r)).sum())
    items = [
        f"Runs: {len(done)} of {n_total} training cells done (seeds {seeds or '-'}, "
        f"{', '.join(map(str, eps)) or '-'} episodes per evaluation); "
        f"{int((main.n_done > 0).sum())} (method, task) cells have a number.",
    ]
    items += _order_items(main) + _correlation_items(corr)
    one_seed = len(seeds) <= 1
    items += [
        "How sure: "
        + (
            "one seed per task, so intervals come from resampling tasks, not seeds; "
            if one_seed
            else ""
        )
        + f"one evaluation of {eps[-1] if eps else 10} episodes has a standard error of up to "
        f"{50 / math.sqrt(eps[-1] if eps else 10):.0f} points, and top-5 "
        "averages five such evaluations of one run. Differences of a few points between "
        "methods on one task are noise; the suite-level IQM and probability of improvement are "
        "the numbers to read.",
        "Next tiers: seeds 1 and 2 give seed intervals (stratified bootstrap) and the paper's "
        "mean ± std over 3 seeds. The paper's ablations (dispersive loss, flow ratio, demos, "
        "CFG form, NFE) have their own report: `make ablations`.",
    ]
    if reference is None:
        items.append("No reference method named in the experiment: no improvement test.")
    return items
