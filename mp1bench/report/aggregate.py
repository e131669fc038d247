"""Pure reductions of collected grid cells (collect.py's DataFrame) into table-ready numbers:
per task over seeds, then per table column over tasks, following protocols.py; no I/O."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from mp1bench.records import protocols
from mp1bench.report import paper, stats

KEYS = ["group", "variant", "method", "task"]
TABLE1_COUNTS = paper.TABLE1_COUNTS  # tasks per Table 1 column in the paper (layout.toml)


def main_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Return the cells of plain training groups (default variant, no runtime settings)."""
    plain = df["runtime"].map(lambda r: not r) & (df["variant"] == "default")
    return df[plain]


def per_task(
    df: pd.DataFrame, score: str = "top5", ddof: int = protocols.DEFAULT_DDOF
) -> pd.DataFrame:
    """Return one row per (group, variant, method, task): seed mean/std of `score` in percent,
    inference ms mean/std, seeds done of seeds asked, the Wilson 95% interval (percent) of
    the final evaluation's episodes pooled over seeds, and the median step at which the final
    evaluation's successful episodes succeeded."""
    out: list[dict[str, Any]] = []
    for key, cell in df.groupby(KEYS, sort=False):
        done = cell[cell["state"] == "done"]
        mean, std = protocols.aggregate_seeds(100.0 * done[score].astype(float), ddof)
        ims, istd = protocols.aggregate_seeds(done["infer_ms"].astype(float), ddof)
        finals = [e[-1] for e in done["episodes"] if e]
        k, n = int(sum(sum(map(bool, f)) for f in finals)), int(sum(len(f) for f in finals))
        lo, hi = stats.wilson_interval(k, n)
        steps = [x for row in done["success_steps"] for x in (row or []) if x is not None]
        first = cell.iloc[0]
        out.append(
            {
                **dict(zip(KEYS, key)),
                "suite": first["suite"],
                "difficulty": first["difficulty"],
                "in_table1": bool(first["in_table1"]),
                "overrides": first["overrides"],
                "runtime": first["runtime"],
                "n_done": len(done),
                "n_seeds": len(cell),
                "mean": mean,
                "std": std,
                "infer_ms": ims,
                "infer_std": istd,
                "nfe": done["nfe"].dropna().iloc[0] if done["nfe"].notna().any() else np.nan,
                "final_k": k,
                "final_n": n,
                "wilson_lo": 100 * lo,
                "wilson_hi": 100 * hi,
                "success_step": float(np.median(steps)) if steps else np.nan,
                "detail": "; ".join(sorted({d for d in cell["detail"].dropna() if d})),
            }
        )
    return pd.DataFrame(out)


def columns_of(tasks: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Return Table 1's column key -> the per-task rows it averages (37 tasks for "average")."""
    t1 = tasks[tasks["in_table1"]]
    cols: dict[str, pd.DataFrame] = {}
    for task in paper.TASK_COLUMNS:
        cols[task] = t1[t1["task"] == task]
    for group in paper.GROUP_COLUMNS:
        cols[group] = t1[t1["difficulty"] == group]
    cols["average"] = t1
    return cols


def reduce_columns(
    columns: dict[str, pd.DataFrame],
    value: str = "mean",
    spread: str = "std",
    counts: dict[str, int] | None = None,
) -> dict[str, dict[str, float]]:
    """Return per column {mean, std, done, total, seeds}: the paper's mean over the column's
    tasks and mean of their stds (`protocols.aggregate_tasks`), over tasks with at least one
    done seed; `seeds` is the most done seeds of a task (1: the std means nothing)."""
    out = {}
    for key, rows in columns.items():
        ok = rows[rows["n_done"] > 0]
        m, s = protocols.aggregate_tasks(ok[value], ok[spread])
        total = (counts or {}).get(key, len(rows))
        seeds = int(ok["n_done"].max()) if len(ok) else 0
        out[key] = {"mean": m, "std": s, "done": len(ok), "total": total, "seeds": seeds}
    return out


def by_method(
    tasks: pd.DataFrame, value: str = "mean", spread: str = "std"
) -> dict[str, dict[str, dict[str, float]]]:
    """Return method -> Table 1 column -> {mean, std, done, total} for one group's tasks."""
    return {
        m: reduce_columns(columns_of(t), value, spread, TABLE1_COUNTS)
        for m, t in tasks.groupby("method", sort=False)
    }


def score_matrix(df: pd.DataFrame, score: str = "top5") -> np.ndarray:
    """Return a task x seed matrix of `score` (NaN for missing cells) of one method's cells."""
    piv = df.assign(**{score: df[score].astype(float)}).pivot_table(
        index="task", columns="seed", values=score, aggfunc="first", dropna=False
    )
    return piv.to_numpy(dtype=float)


MIN_TASKS_TO_RESAMPLE = 5  # fewer tasks of one seed each: no task-bootstrap interval


def iqm_by_method(df: pd.DataFrame, reps: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Return per method its IQM of top-5 scores over tasks x seeds (percent) with a 95%
    bootstrap interval, over the tasks where it has at least one done run: stratified (seeds
    resampled within tasks) with two seeds or more, else over tasks (one seed per task leaves
    no seed to resample); `interval` names which."""
    out = []
    for method, cells in df[df["state"] == "done"].groupby("method", sort=False):
        mat = score_matrix(cells)
        mat = mat[~np.all(np.isnan(mat), axis=1)]
        seeds = int(np.max(np.sum(~np.isnan(mat), axis=1))) if mat.size else 0
        if seeds >= 2:
            point, lo, hi = stats.stratified_bootstrap_ci(mat, stats.iqm, reps=reps, seed=seed)
            interval = "seeds within tasks"
        elif mat.shape[0] >= MIN_TASKS_TO_RESAMPLE:  # one seed per task: resample the tasks
            point, lo, hi = stats.task_bootstrap_ci(mat, stats.iqm, reps=reps, seed=seed)
            interval = "tasks"
        else:  # one seed on a handful of tasks: an interval would only show which tasks ran
            point, lo, hi = float(stats.iqm(mat[~np.isnan(mat)])), math.nan, math.nan
            interval = f"none: {mat.shape[0]} tasks x 1 seed"
        out.append(
            {
                "method": method,
                "iqm": 100 * point,
                "lo": 100 * lo,
                "hi": 100 * hi,
                "tasks": mat.shape[0],
                "runs": int(np.sum(~np.isnan(mat))),
                "seeds": seeds,
                "interval": interval,
            }
        )
    return pd.DataFrame(out)


def improvement(
    df: pd.DataFrame, x: str, y: str, reps: int = 2000, seed: int = 0
) -> tuple[float, float, float, int] | None:
    """Return (P(x > y), low, high, tasks) over the tasks both methods have runs on, or None."""
    done = df[df["state"] == "done"]
    tx, ty = set(done[done.method == x].task), set(done[done.method == y].task)
    common = sorted(tx & ty)
    if not common:
        return None
    mx = score_matrix(done[(done.method == x) & done.task.isin(common)])
    my = score_matrix(done[(done.method == y) & done.task.isin(common)])
    return (*stats.probability_of_improvement(mx, my, reps=reps, seed=seed), len(common))


def curves(df: pd.DataFrame, ddof: int = protocols.DEFAULT_DDOF) -> pd.DataFrame:
    """Return per (method, task, epoch) the mean and std over seeds of the success rate (%)."""
    rows = []
    for (method, task), cell in df[df["state"] == "done"].groupby(["method", "task"], sort=False):
        by_epoch: dict[int, list[float]] = {}
        for epochs, rates in zip(cell["eval_epochs"], cell["success_rates"]):
            for e, r in zip(epochs, rates):
                by_epoch.setdefault(int(e), []).append(100.0 * float(r))
        for e in sorted(by_epoch):
            m, s = protocols.aggregate_seeds(by_epoch[e], ddof)
            rows.append(
                {
                    "method": method,
                    "task": task,
                    "epoch": e,
                    "mean": m,
                    "std": s,
                    "n": len(by_epoch[e]),
                }
            )
    return pd.DataFrame(rows, columns=["method", "task", "epoch", "mean", "std", "n"])


def sweep(tasks: pd.DataFrame, x_of: Any) -> pd.DataFrame:
    """Return per (method, x) the mean over tasks of task means and the mean of task stds, with
    x = x_of(per-task row) (e.g. n_demos or NFE); rows with x None or no done seed are left out.
    Each method's points average the same tasks: those it has at every x (a point over more
    tasks than its neighbours would move for the tasks, not for x); `tasks` counts them."""
    t = tasks[tasks["n_done"] > 0].copy()
    t["x"] = [x_of(r) for _, r in t.iterrows()]
    t = t[t["x"].notna()]
    rows = []
    for method, gm in t.groupby("method", sort=True):
        common = set.intersection(*(set(g["task"]) for _, g in gm.groupby("x")))
        for x, g in gm[gm["task"].isin(common)].groupby("x", sort=True):
            m, s = protocols.aggregate_tasks(g["mean"], g["std"])
            rows.append(
                {
                    "method": method,
                    "x": float(x),
                    "mean": m,
                    "std": s,
                    "tasks": len(g),
                    "infer_ms": float(np.nanmean(g["infer_ms"]))
                    if g["infer_ms"].notna().any()
                    else np.nan,
                }
            )
    return pd.DataFrame(rows, columns=["method", "x", "mean", "std", "tasks", "infer_ms"])


def provenance(df: pd.DataFrame) -> dict[str, Any]:
    """Return what produced a set of cells: profiles, epochs, episodes, seeds, runs done/asked."""
    done = df[df["state"] == "done"]
    src = done if len(done) else df

    def vals(col: str) -> list[Any]:
        return sorted(
            {int(v) if isinstance(v, float) and v.is_integer() else v for v in src[col].dropna()},
            key=str,
        )

    return {
        "profiles": vals("profile"),
        "epochs": vals("epochs"),
        "episodes": vals("eval_episodes"),
        "seeds": sorted({int(s) for s in df["seed"]}),
        "done": _runs(done),
        "total": _runs(df),
    }


def _runs(df: pd.DataFrame) -> int:
    """Return how many training runs `df`'s cells come from: a run that serves several cells
    (an evaluation variant, a default shared by two groups) counts once, a cell with no run
    (its task not installed) on its own."""
    if "run_id" not in df:
        return len(df)
    ids = df["run_id"]
    return int(ids.nunique() + ids.isna().sum())
