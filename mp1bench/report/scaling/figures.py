"""The scaling report's figure: success against training steps or time, per task and method,
with its 95% band, a part-way run dashed."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from mp1bench.report.plots import method_colours, save_figure


def scaling_curves(
    curves: pd.DataFrame,
    x: str,
    xlabel: str,
    path: Path,
    subtitle: str,
    name_of: Callable[[str], str] = str,
    budget: tuple[float, str] | None = None,
    order: list[str] | None = None,
    xlim: tuple[float, float] | None = None,
    panels: Sequence[str] | None = None,
) -> Path:
    """Draw success (%) against `x` per task (one panel each, in `panels`' order when given,
    else as the rows come) and method, with the 95% band
    (columns task, method, x, mean, lo, hi, partial): a method's points from a part-way run
    are joined by a dashed line and its legend entry says so. `budget` (x, legend entry)
    draws a dotted vertical line there (e.g. a shorter profile's steps). `order` fixes each
    method's legend place (default: as the rows come); its colour is the method's own
    (`method_colours`)."""
    import matplotlib.pyplot as plt  # after plots.py has chosen the Agg backend

    have = set(curves["task"])
    tasks = [t for t in (panels or dict.fromkeys(curves["task"])) if t in have]
    ncol = min(len(tasks), 4)
    nrow = -(-len(tasks) // ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(3.0 * ncol + 1.0, 3.2 * nrow + 0.8), squeeze=False, sharey=True
    )
    methods = [m for m in (order or dict.fromkeys(curves["method"])) if m in set(curves.method)]
    colours = method_colours(order or methods)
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
            ax.axvline(budget[0], color="grey", ls=":", lw=1, label=budget[1] if first else None)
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
    return save_figure(fig, path, subtitle)
