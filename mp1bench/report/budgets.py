"""What a longer-budget profile's Table-1 report adds (a profile with `compare_with`): the
paper's top-5 score beside the final weights on held-out episodes, each method's mean at this
budget beside the other profile's and the paper's, and which tiers of the campaign are done."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import paper
from mp1bench.report import sections as sec
from mp1bench.report import tables as tb
from mp1bench.report.collect import collect
from mp1bench.report.paper import METHOD_LABELS


def _label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def top5_optimism(rate: float, episodes: int, evaluations: int, reps: int = 200_000) -> float:
    """Return the expected mean of the best five of `evaluations` evaluations of `episodes`
    episodes each of a policy whose true success rate is `rate` and never changes (seeded
    simulation): what the paper's score reads where training has stopped improving."""
    rng = np.random.default_rng(0)
    draws = rng.binomial(episodes, rate, size=(reps, evaluations)) / episodes
    best = np.sort(draws, axis=1)[:, -min(5, evaluations) :]
    return float(best.mean())


def _paired(diff: pd.Series) -> str:
    """Return a per-task paired difference's mean (points) with its Student-t 95% interval
    over tasks (the mean alone for one task)."""
    from scipy import stats as st

    n, mean = len(diff), float(diff.mean())
    if n < 2:
        return f"{mean:+.1f}"
    half = float(st.t.ppf(0.975, n - 1) * diff.std(ddof=1) / np.sqrt(n))
    return f"{mean:+.1f} [{mean - half:+.1f}, {mean + half:+.1f}]"


def held_out_table(main: pd.DataFrame) -> pd.DataFrame:
    """Return per method: tasks with both numbers, mean top-5 (%), the final weights' mean on
    the last periodic evaluation's episodes and on held-out episodes (%), and two paired
    differences over tasks: final − top-5 (what the paper's score misses of the last weights)
    and held-out − last periodic evaluation (the same weights on two samples of episodes:
    sampling alone, with the per-task luck of the periodic evaluation's fixed seeds)."""
    done = main[(main.state == "done") & main.held_out.notna()]
    rows = []
    for method, cells in done.groupby("method", sort=False):
        by_task = cells.groupby("task")[["top5", "final", "held_out"]].mean() * 100
        rows.append(
            {
                "Method": _label(method),
                "tasks": len(by_task),
                "top-5 of periodic evaluations (%)": f"{by_task.top5.mean():.1f}",
                "final weights, last periodic evaluation (%)": f"{by_task.final.mean():.1f}",
                "final weights, held-out episodes (%)": f"{by_task.held_out.mean():.1f}",
                "final − top-5 (points)": _paired(by_task.held_out - by_task.top5),
                "held-out − last periodic (points)": _paired(by_task.held_out - by_task.final),
            }
        )
    return pd.DataFrame(rows)


def _task_means(df: pd.DataFrame) -> pd.DataFrame:
    """Return the done main-grid cells' top-5 (%) as a (task x method) frame (seed means)."""
    done = agg.main_rows(df)
    done = done[done.state == "done"]
    return done.groupby(["task", "method"])["top5"].mean().unstack() * 100


def budget_table(df: pd.DataFrame, other: pd.DataFrame, names: tuple[str, str]) -> pd.DataFrame:
    """Return per method its mean top-5 over the tasks it has at both budgets: at the other
    profile (names[1]), at this one (names[0]), the gain, and the paper's 37-task average."""
    here, there = _task_means(df), _task_means(other)
    rows = []
    for method in here.columns:
        if method not in there.columns:
            continue
        both = here[method].dropna().index.intersection(there[method].dropna().index)
        if not len(both):
            continue
        a, b = there.loc[both, method].mean(), here.loc[both, method].mean()
        theirs = paper.paper_value("table1", method, "average")
        rows.append(
            {
                "Method": _label(method),
                "tasks": len(both),
                f"{names[1]} (%)": round(a, 1),
                f"{names[0]} (%)": round(b, 1),
                "gain (points)": round(b - a, 1),
                "paper: 37-task average (%)": round(theirs[0], 1) if theirs else None,
            }
        )
    return pd.DataFrame(rows).sort_values(f"{names[0]} (%)", ascending=False, kind="stable")


def tier_table(df: pd.DataFrame) -> pd.DataFrame:
    """Return the main grid's cells done per method and suite ("done / all")."""
    main = agg.main_rows(df)
    rows = []
    for method, cells in main.groupby("method", sort=False):
        row: dict[str, Any] = {"Method": _label(method)}
        for suite, sc in cells.groupby("suite", sort=False):
            row[str(suite)] = f"{int((sc.state == 'done').sum())} / {len(sc)}"
        rows.append(row)
    return pd.DataFrame(rows)


def budget_sections(df: pd.DataFrame, job: Any, compare_with: str, fdir: Path) -> list[sec.Section]:
    """Return the report's part on budgets: the cells done, each method at both budgets (its
    figure drawn into `fdir`) and the paper's top-5 beside the final weights."""
    prov = agg.provenance(agg.main_rows(df))
    here_name = f"{job.profile or 'this profile'}"
    tiers = tier_table(df)
    caption = tb.caption_of("Campaign: main-grid cells done per method and suite", prov)
    out: list[sec.Section] = [
        sec.Heading("Budgets and the final weights"),
        sec.Table("tiers", tiers, caption, "Cells done"),
    ]
    other = collect(job.experiment, job.root, compare_with, job.seeds)
    budgets = budget_table(df, other, (here_name, compare_with))
    if len(budgets):
        extra = (
            "Each method over the tasks it has at both budgets (one mean of top-5 per task); "
            "the paper's column is its 37-task average, at 1000 epochs (3000 on Adroit)"
        )
        caption = tb.caption_of(f"Budget: {compare_with} beside {here_name}", prov, extra)
        fig = budget_plot(budgets, (here_name, compare_with), fdir / "budgets.png", caption)
        title = f"Each method at the {compare_with} budget, at this one, and in the paper"
        after = (f"![budgets](figures/{fig.name})",)
        out.append(sec.Table("budget_means", budgets, caption, title, after))
    held = held_out_table(agg.main_rows(df))
    if len(held):
        caption = tb.caption_of(
            "The paper's top-5 beside the final weights", prov, _held_out_caption(df)
        )
        out.append(
            sec.Table("held_out", held, caption, "The paper's top-5 beside the final weights")
        )
    return out


def _held_out_caption(df: pd.DataFrame) -> str:
    """Return what the held-out table compares, with top-5's optimism at this schedule."""
    n = int(df.held_out_n.dropna().max())
    evals = max(len(e) for e in agg.main_rows(df).eval_epochs if isinstance(e, list))
    eps = int(df.eval_episodes.dropna().max())
    optimism = 100 * (top5_optimism(0.5, eps, evals) - 0.5)
    return (
        f"final weights on {n} held-out episodes (on seeds that no periodic evaluation used); "
        f"top-5 is the paper's score, the mean of the best five of {evals} evaluations of "
        f"{eps} episodes, which reads {optimism:+.1f} points above a constant true rate of "
        f"50% by chance alone (seeded simulation); the last periodic evaluation is the same "
        f"final weights on that evaluation's {eps} episodes, so held-out − last periodic is "
        f"sampling alone; intervals: Student-t 95% over tasks (paired per task)"
    )


def budget_plot(table: pd.DataFrame, names: tuple[str, str], path: Path, subtitle: str) -> Path:
    """Draw each method's mean at the other budget (pale), at this one (full) and the paper's
    37-task average (hollow), side by side per method: does the order turn with budget?"""
    import matplotlib.pyplot as plt

    from mp1bench.report.plots import FIGSIZE, method_colours, save_figure

    colours = method_colours(list(table.Method))
    fig, ax = plt.subplots(figsize=FIGSIZE)
    x = np.arange(len(table))
    width = 0.27
    columns = [f"{names[1]} (%)", f"{names[0]} (%)", "paper: 37-task average (%)"]
    styles = [{"alpha": 0.35}, {}, {"fill": False, "linewidth": 1.5}]
    legends = [f"{names[1]}", f"{names[0]}", "paper (37-task average)"]
    for i, (col, style, name) in enumerate(zip(columns, styles, legends)):
        values = table[col].astype(float).to_numpy()
        c = [colours[m] for m in table.Method]
        kw = {"edgecolor": c} if style.get("fill") is False else {"color": c}
        bars = ax.bar(x + (i - 1) * width, np.nan_to_num(values), width, **kw, **style)
        bars.set_label(name)
        for xi, v in zip(x + (i - 1) * width, values):
            if np.isfinite(v):
                ax.text(xi, v + 1, f"{v:.0f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, [f"{m}\n({n} tasks)" for m, n in zip(table.Method, table.tasks)])
    ax.set_ylabel("mean success (%)")
    ax.set_ylim(0, 105)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, 1.12), ncol=3, frameon=False, fontsize=8)
    ax.set_title("Mean success at two budgets and in the paper", pad=24)
    return save_figure(fig, path, subtitle)
