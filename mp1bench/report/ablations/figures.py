"""The ablations report's figure of paired differences: per comparison each task's difference,
the paper's beside where it prints one, and their mean with its interval."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from mp1bench.report.plots import FIGSIZE, save_figure


class Paired(NamedTuple):
    """One panel of `paired_differences`: a comparison's per-task differences (points, tasks
    in the order to draw top to bottom), their mean and interval (low NaN: none), and the
    paper's per-task difference where it prints one (None elsewhere; empty: nowhere)."""

    name: str
    tasks: Sequence[str]
    diffs: Sequence[float]
    mean: float
    lo: float
    hi: float
    paper: Sequence[float | None] = ()


def paired_differences(
    panels: Sequence[Paired | tuple], title: str, path: Path, subtitle: str
) -> Path:
    """Draw, one panel per comparison, each task's difference as a dot (the paper's, where
    given, as a hollow one on the same row), the mean with its interval as a bar below the
    tasks (no bar when there is no interval), and a line at 0."""
    import matplotlib.pyplot as plt  # after plots.py has chosen the Agg backend

    fig, axes = plt.subplots(1, len(panels), figsize=FIGSIZE, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        p = Paired(*panel)
        ys = list(range(len(p.tasks), 0, -1))  # the first task on top, the mean at 0
        ax.scatter(p.diffs, ys, color="tab:blue", zorder=3, label="ours")
        papers = [(v, y) for v, y in zip(p.paper, ys) if v is not None]
        if papers:
            ax.scatter([v for v, _ in papers], [y for _, y in papers], facecolors="none",
                       edgecolors="tab:blue", zorder=3, label="the paper's")  # fmt: skip
        ax.set_yticks([*ys, 0], [*p.tasks, "mean"], fontsize=7)
        ax.axvline(0, color="grey", linewidth=0.8)
        err = None if p.lo != p.lo else [[p.mean - p.lo], [p.hi - p.mean]]
        what = "mean, 95% interval" if err else "mean (too few tasks for an interval)"
        ax.errorbar([p.mean], [0], xerr=err, marker="D", color="tab:red", capsize=4, label=what)
        ax.set_ylim(-0.8, len(p.tasks) + 0.6)
        ax.set_title(textwrap.fill(p.name, 32), fontsize=8)  # long names: two lines, no overlap
        ax.set_xlabel("difference (points)")
    # one legend for all panels, above them, where it hides no task's dot
    seen: dict[str, Any] = {}
    for ax in axes[0]:
        for handle, name in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(name, handle)
    fig.suptitle(title, fontsize=10)
    fig.legend(list(seen.values()), list(seen), loc="upper center", ncol=len(seen), fontsize=7,
               bbox_to_anchor=(0.5, 0.95), frameon=False)  # fmt: skip
    return save_figure(fig, path, subtitle, top=0.92)
