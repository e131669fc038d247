"""Draw the report's figures from already-computed numbers (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

FIGSIZE = (8.0, 5.0)
DPI = 100  # every figure is FIGSIZE * DPI = 800 x 500 pixels


def _save(fig: plt.Figure, path: Path, subtitle: str) -> Path:
    fig.text(0.5, 0.005, subtitle, ha="center", va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def scatter_success_time(points: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw success (%) against inference ms, one labelled point per method (columns method,
    infer_ms, success, and optional paper_ms/paper_success drawn hollow)."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for _, p in points.iterrows():
        ax.scatter(p["infer_ms"], p["success"], s=60)
        ax.annotate(
            p["method"], (p["infer_ms"], p["success"]), xytext=(4, 4), textcoords="offset points"
        )
        if "paper_ms" in p and pd.notna(p.get("paper_ms")):
            ax.scatter(
                p["paper_ms"], p["paper_success"], s=60, facecolors="none", edgecolors="grey"
            )
            ax.annotate(
                f"{p['method']} (paper)",
                (p["paper_ms"], p["paper_success"]),
                xytext=(4, -10),
                textcoords="offset points",
                color="grey",
            )
    ax.set_xscale("log")
    ax.set_xlabel("inference time per action chunk (ms, log scale)")
    ax.set_ylabel("success rate (%)")
    ax.set_title("Success vs inference time (hollow: the paper's numbers)")
    return _save(fig, path, subtitle)


def learning_curves(curves: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw success (%) over epochs per task (one panel each) and method, with a band of one
    std over seeds (columns method, task, epoch, mean, std)."""
    tasks = list(dict.fromkeys(curves["task"]))
    ncol = min(len(tasks), 4)
    nrow = -(-len(tasks) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=FIGSIZE, squeeze=False, sharey=True)
    for ax, task in zip(axes.flat, tasks):
        for method, c in curves[curves["task"] == task].groupby("method", sort=False):
            line = ax.plot(c["epoch"], c["mean"], marker="o", ms=3, label=method)[0]
            ax.fill_between(
                c["epoch"],
                c["mean"] - c["std"].fillna(0),
                c["mean"] + c["std"].fillna(0),
                alpha=0.2,
                color=line.get_color(),
            )
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("epoch")
    for ax in list(axes.flat)[len(tasks) :]:
        ax.axis("off")
    axes[0][0].set_ylabel("success rate (%)")
    axes[0][0].legend(fontsize=7)
    return _save(fig, path, subtitle)


def sweep_plot(
    sweep: pd.DataFrame, xlabel: str, title: str, path: Path, subtitle: str, logx: bool = False
) -> Path:
    """Draw mean success (%) against x per method with error bars (columns method, x, mean,
    std)."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for method, s in sweep.groupby("method", sort=False):
        ax.errorbar(s["x"], s["mean"], yerr=s["std"].fillna(0), marker="o", capsize=3, label=method)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%)")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path, subtitle)


def iqm_plot(iqm: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw each method's IQM (%) with its 95% interval as a horizontal bar (columns method,
    iqm, lo, hi)."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    y = range(len(iqm))
    ax.hlines(list(y), iqm["lo"], iqm["hi"], lw=8, alpha=0.4)
    ax.plot(iqm["iqm"], list(y), "k|", ms=16)
    ax.set_yticks(list(y), list(iqm["method"]))
    ax.set_xlabel("IQM of top-5 success over tasks x seeds (%), 95% stratified bootstrap CI")
    ax.set_title("Interquartile mean per method")
    return _save(fig, path, subtitle)


def ours_vs_paper_plot(points: pd.DataFrame, path: Path, subtitle: str, title: str) -> Path:
    """Draw our success (%) against the paper's, one point per method and column (columns
    method, column, ours, paper), with the diagonal y = x."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for method, g in points.groupby("method", sort=False):
        colour = ax.scatter([], [], label=method).get_facecolor()[0]
        for _, p in g.iterrows():  # triangles: one-task columns; circles: difficulty groups
            marker = "^" if p.get("kind") == "task" else "o"
            ax.scatter(p["paper"], p["ours"], color=colour, marker=marker)
            ax.annotate(p["column"], (p["paper"], p["ours"]), xytext=(3, 3), fontsize=6,
                        textcoords="offset points")  # fmt: skip
    ax.plot([0, 100], [0, 100], color="grey", linewidth=0.8, linestyle="--")
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.set_xlabel("paper: success rate (%)")
    ax.set_ylabel("ours: success rate (%)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, path, subtitle)


def scaling_curves(
    curves: pd.DataFrame,
    x: str,
    xlabel: str,
    path: Path,
    subtitle: str,
    name_of: Callable[[str], str] = str,
    budget: float | None = None,
    order: list[str] | None = None,
    xlim: tuple[float, float] | None = None,
) -> Path:
    """Draw success (%) against `x` per task (one panel each) and method, with the 95% band
    (columns task, method, x, mean, lo, hi, partial): a method's points from a part-way run
    are joined by a dashed line and its legend entry says so. `budget` draws a dotted
    vertical line there (the cpu profile's steps). `order` fixes each method's colour and
    legend place (default: as the rows come)."""
    tasks = list(dict.fromkeys(curves["task"]))
    ncol = min(len(tasks), 4)
    nrow = -(-len(tasks) // ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(3.0 * ncol + 1.0, 3.2 * nrow + 0.8), squeeze=False, sharey=True
    )
    methods = [m for m in (order or dict.fromkeys(curves["method"])) if m in set(curves.method)]
    colours = {m: f"C{i}" for i, m in enumerate(order or methods)}
    for ax, task in zip(axes.flat, tasks):
        for method in methods:
            c = curves[(curves["task"] == task) & (curves["method"] == method)].sort_values(x)
            if c.empty:
                continue
            part = bool(c["partial"].any())
            ax.plot(
                c[x], c["mean"], marker="o", ms=3, color=colours[method], ls="--" if part else "-",
                label=name_of(method) + (" (part-way)" if part else ""),
            )  # fmt: skip
            ax.fill_between(c[x], c["lo"], c["hi"], alpha=0.15, color=colours[method], lw=0)
        if budget is not None:
            first = ax is axes.flat[0]
            ax.axvline(
                budget, color="grey", ls=":", lw=1, label="cpu profile's steps" if first else None
            )
        ax.set_xscale("log")
        if xlim is not None:
            ax.set_xlim(*xlim)
        ax.set_ylim(-2, 102)
        ax.set_title(task, fontsize=10)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
    for ax in list(axes.flat)[len(tasks) :]:
        ax.axis("off")
    for row in axes:
        row[0].set_ylabel("success rate (%), 95% band")
    fig.text(0.5, 0.005, subtitle, ha="center", va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return path
