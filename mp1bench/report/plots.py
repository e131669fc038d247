"""Draw the report's figures from already-computed numbers (matplotlib, Agg backend): the
shared size, colours and footnote, and the standard report's figures (the scaling and
ablations reports draw their own with these)."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.lines  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import pandas as pd  # noqa: E402

from mp1bench.report.paper import METHOD_LABELS  # noqa: E402

FIGSIZE = (8.0, 5.0)
NO_METADATA = {"Software": None}  # a PNG says nothing of the machine that drew it
DPI = 100  # every figure is FIGSIZE * DPI = 800 x 500 pixels
# One colour per method in every figure, by registry name; other methods (a plugin, a method
# only the paper ran) take the colours after these, in the order a figure draws them.
METHOD_COLOURS = {"mp1": "C0", "dp3": "C1", "flowpolicy": "C2", "simple_dp3": "C3"}


def method_key(name: str) -> str:
    """Return the registry name behind a figure's method name: a registry name, the paper's
    label ("MP1") or a label with a note after it ("DP3 (DDIM steps)"); else `name`."""
    for key, text in METHOD_LABELS.items():
        if name in (key, text) or name.startswith(text + " ("):
            return key
    return name


def _success_top(frames: Sequence[pd.DataFrame]) -> float:
    """Return a success axis' top: a little above the highest mean (+ std where given)."""
    tops = [(f["mean"] + f["std"].fillna(0) if "std" in f else f["mean"]).max() for f in frames]
    return min(105.0, 1.1 * max([t for t in tops if t == t] or [100.0]) + 2)


def method_colours(names: Sequence[str]) -> dict[str, str]:
    """Return each name's colour: its method's fixed one, else the next unused C-colour."""
    fixed = {n: METHOD_COLOURS[method_key(n)] for n in names if method_key(n) in METHOD_COLOURS}
    spare = (f"C{i}" for i in range(10) if f"C{i}" not in METHOD_COLOURS.values())
    others = [n for n in dict.fromkeys(names) if n not in fixed]
    return fixed | {n: next(spare, "k") for n in others}


FOOT_PT = 7  # the footnote's font size (points)


def _foot(fig: plt.Figure, subtitle: str) -> float:
    """Write `subtitle` at the foot of `fig`, wrapped to lines that fit its width, and return
    the fraction of its height the footnote takes (for the axes' layout above it)."""
    width = max(40, int(fig.get_figwidth() * 72 / (FOOT_PT * 0.6)))  # ~0.6 em per character
    foot = textwrap.fill(subtitle, width)
    fig.text(0.5, 0.01, foot, ha="center", va="bottom", fontsize=FOOT_PT)
    lines = foot.count("\n") + 1
    return (lines * FOOT_PT * 1.3 + 6) / (fig.get_figheight() * 72)


def save_figure(fig: plt.Figure, path: Path, subtitle: str, top: float = 1.0) -> Path:
    """Write `fig` with `subtitle` at its foot, the axes laid out below `top` (a fraction)."""
    fig.tight_layout(rect=(0, _foot(fig, subtitle), 1, top))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, metadata=NO_METADATA)
    plt.close(fig)
    return path


def with_task_counts(rows: pd.DataFrame) -> list[str]:
    """Return the labels of `rows` (columns method and optional tasks), each method followed
    by "(k tasks)" when the task counts differ (a campaign under way), so a mean over a few
    easy tasks is not read as one over all of them; the plain names when equal or absent."""
    methods = [str(m) for m in rows["method"]]
    if "tasks" not in rows or rows["tasks"].nunique() < 2:
        return methods
    return [f"{m} ({int(n)} task{'s' if int(n) != 1 else ''})" for m, n in zip(methods, rows.tasks)]


def scatter_success_time(points: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw success (%) against inference ms per method: ours in the left panel, the paper's
    (another machine and network size) in the right one, each on its own axes (columns
    method, infer_ms, success, and optional paper_ms / paper_success / tasks, the number of
    tasks behind our mean, named in our panel when the methods' counts differ)."""
    paper = "paper_ms" in points and points["paper_ms"].notna().any()
    fig, axes = plt.subplots(1, 2 if paper else 1, figsize=FIGSIZE, squeeze=False)
    panels = [("infer_ms", "success", "ours (this harness's profile and machine)")]
    if paper:
        panels.append(("paper_ms", "paper_success", "the paper's (RTX 4090, its network size)"))
    colours = method_colours(list(points["method"]))
    ours_names = with_task_counts(points)  # our legend only: the paper's are 37 tasks each
    for ax, (x, y, name) in zip(axes[0], panels):
        for i, ((_, p), shown) in enumerate(zip(points.iterrows(), ours_names)):
            if pd.isna(p.get(x)) or pd.isna(p.get(y)):
                continue
            colour = colours[p["method"]]
            ax.scatter(p[x], p[y], s=60, color=colour, alpha=0.8, label=shown)
            # the short name beside the dot (it must fit), alternately above and below
            ax.annotate(p["method"], (p[x], p[y]), xytext=(7, 7 if i % 2 == 0 else -13),
                        textcoords="offset points", fontsize=7, color=colour)  # fmt: skip
        ax.set_xscale("log")
        ax.margins(x=0.15)  # room for the names beside the outermost dots
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("ms per action chunk (log)")
        ax.set_title(name, fontsize=9)
        ax.set_ylim(0, 100)
    axes[0][0].set_ylabel("success rate (%)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Success vs inference time: two machines, two sizes, two panels", fontsize=10)
    return save_figure(fig, path, subtitle)


MARKERS = ("o", "s", "^", "D", "v", "P")
DASHES = ("-", "--", "-.", ":")


def learning_curves(curves: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw success (%) over epochs per task (one panel each) and method, with a band of one
    std over seeds (columns method, task, epoch, mean, std); each method has its own marker
    and dash and sits a hair apart sideways, so that methods with equal values stay visible."""
    tasks = list(dict.fromkeys(curves["task"]))
    ncol = min(len(tasks), 4)
    nrow = -(-len(tasks) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=FIGSIZE, squeeze=False, sharey=True)
    colours = method_colours(list(curves["method"]))
    methods = list(dict.fromkeys(curves["method"]))
    span = max(1.0, float(curves["epoch"].max() - curves["epoch"].min()))
    for ax, task in zip(axes.flat, tasks):
        for method, c in curves[curves["task"] == task].groupby("method", sort=False):
            i = methods.index(method)  # equal values stay visible: own marker, dash, offset
            shift = (i - (len(methods) - 1) / 2) * 0.012 * span
            line = ax.plot(
                c["epoch"] + shift,
                c["mean"],
                marker=MARKERS[i % len(MARKERS)],
                linestyle=DASHES[i % len(DASHES)],
                ms=3.5,
                label=method,
                color=colours[method],
            )[0]
            ax.fill_between(
                c["epoch"] + shift,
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
    return save_figure(fig, path, subtitle)


def _over(method: str, points: pd.DataFrame) -> str:
    """Return a sweep's legend label: the method and how many tasks each point averages."""
    n = sorted({int(v) for v in points.get("tasks", pd.Series(dtype=float)).dropna()})
    if not n:
        return method
    return f"{method} ({n[0]} task{'s' if n[0] != 1 else ''})" if len(n) == 1 else method


def sweep_panels(
    panels: list[tuple[pd.DataFrame, str]], title: str, path: Path, subtitle: str
) -> Path:
    """Draw mean success (%) against x per method with error bars, one panel per (sweep,
    x label) on its own log axis, ticked at every measured x, the y axis from 0 (columns
    method, x, mean, std)."""
    fig, axes = plt.subplots(1, len(panels), figsize=FIGSIZE, squeeze=False, sharey=True)
    colours = method_colours([m for sweep, _ in panels for m in sweep["method"]])
    for ax, (sweep, xlabel) in zip(axes[0], panels):
        for method, g in sweep.groupby("method", sort=False):
            ax.errorbar(g["x"], g["mean"], yerr=g["std"].fillna(0), marker="o", capsize=3,
                        label=_over(method, g), color=colours[method])  # fmt: skip
        ax.set_xscale("log")
        xs = sorted({float(v) for v in sweep["x"]})
        ax.set_xticks(xs, [f"{v:g}" for v in xs])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(xlabel)
        ax.legend(fontsize=8)
    axes[0][0].set_ylim(0, _success_top([sweep for sweep, _ in panels]))  # shared, from 0
    axes[0][0].set_ylabel("success rate (%)")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, subtitle)


def sweep_plot(
    sweep: pd.DataFrame,
    xlabel: str,
    title: str,
    path: Path,
    subtitle: str,
    logx: bool = False,
    beside: Mapping[str, pd.DataFrame] | None = None,
) -> Path:
    """Draw mean success (%) against x per method with error bars (columns method, x, mean,
    std), ticked at every measured x, the y axis from 0, and each `beside` curve (columns x,
    mean; e.g. the paper's) dashed."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    colours = method_colours(list(sweep["method"]))
    for method, s in sweep.groupby("method", sort=False):
        yerr = s["std"].fillna(0)
        ax.errorbar(s["x"], s["mean"], yerr=yerr, marker="o", capsize=3, label=_over(method, s),
                    color=colours[method])  # fmt: skip
    free = [c for c in ("C7", "C4", "C5", "C8", "C9", "C6") if c not in colours.values()]
    for (name, s), colour in zip((beside or {}).items(), free):  # not a method's colour
        if len(s):
            ax.plot(s["x"], s["mean"], linestyle="--", marker="x", alpha=0.7, label=name,
                    color=colour)  # fmt: skip
    if logx:
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    xs = sorted({float(v) for v in sweep["x"]})
    ax.set_xticks(xs, [f"{v:g}" for v in xs])  # every measured x, and only those
    beside_frames = [s for s in (beside or {}).values() if len(s)]
    ax.set_ylim(0, _success_top([sweep, *beside_frames]))  # from 0: a 0.4-point gap looks small
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%)")
    ax.set_title(title)
    ax.legend()
    return save_figure(fig, path, subtitle)


def iqm_plot(iqm: pd.DataFrame, path: Path, subtitle: str) -> Path:
    """Draw each method's IQM (%) with its 95% interval as a horizontal bar (columns method,
    iqm, lo, hi, and optional tasks, named beside each method when the counts differ)."""
    iqm = iqm.sort_values("iqm")
    fig, ax = plt.subplots(figsize=FIGSIZE)
    y = list(range(len(iqm)))
    colours = method_colours(list(iqm["method"]))
    ax.hlines(y, iqm["lo"], iqm["hi"], lw=10, alpha=0.35, color=[colours[m] for m in iqm.method])
    ax.plot(iqm["iqm"], y, "k|", ms=22, mew=2)
    for yi, (_, r) in zip(y, iqm.iterrows()):
        ax.annotate(f"{r['iqm']:.1f}", (r["iqm"], yi), xytext=(0, 12), textcoords="offset points",
                    ha="center", fontsize=8)  # fmt: skip
    ax.set_yticks(y, with_task_counts(iqm))
    ax.set_ylim(-0.6, len(y) - 0.4)
    kinds = set(iqm.get("interval", pd.Series(["seeds within tasks"])))
    ci = "95% bootstrap CI"
    if none := all(str(k).startswith("none") for k in kinds):
        how = "no interval: too few tasks of one seed each to resample"
    elif kinds == {"tasks"}:
        how = f"{ci}, tasks resampled (one seed per task)"
    else:
        how = f"{ci}, stratified over seeds"
    ax.set_xlabel(f"IQM of top-5 success over tasks x seeds (%)\n{how}")  # two lines: fits
    ax.set_title("Interquartile mean per method")
    # stand-ins: the bars have one colour per method, the IQM mark is long; no bars, no entry
    mark = matplotlib.lines.Line2D([], [], color="k", marker="|", ls="", ms=11, mew=2)
    bars = matplotlib.lines.Line2D([], [], color="grey", lw=10, alpha=0.35)
    handles = ([] if none else [bars]) + [mark]
    ax.legend(handles, ([] if none else [ci]) + ["IQM"], fontsize=8, loc="lower right")
    return save_figure(fig, path, subtitle)


def _row_label(points: pd.DataFrame, column: str) -> str:
    """Return a row's label: the column's name, and for a group whose tasks are not all done
    yet how many are (the fewest over the methods, if they differ, as 'k-n of m tasks')."""
    name = column.replace("_", " ")
    rows = points[points["column"] == column]
    lo, hi, of = int(rows["tasks"].min()), int(rows["tasks"].max()), int(rows["of"].max())
    if lo >= of:
        return name
    done = str(lo) if lo == hi else f"{lo}-{hi}"
    return f"{name}\n({done} of {of} tasks)"


def ours_vs_paper_plot(points: pd.DataFrame, path: Path, subtitle: str, title: str) -> Path:
    """Draw, per column the paper reports (rows) and method (colours, offset within a row),
    our success (%) as a filled dot and the paper's as a hollow one, joined by a line: one
    scale (success %), the legend saying which is which (columns method, column, ours,
    paper; a group row whose mean is over fewer tasks than the group has (columns tasks,
    of) says how many in its label)."""
    columns = list(dict.fromkeys(points["column"]))
    methods = list(dict.fromkeys(points["method"]))
    fig, ax = plt.subplots(figsize=(FIGSIZE[0], max(FIGSIZE[1], 0.55 * len(columns) + 1.5)))
    step = 0.7 / max(len(methods), 1)
    colours = method_colours(methods)
    for i, method in enumerate(methods):
        colour = colours[method]
        g = points[points["method"] == method]
        ys = [columns.index(c) + (i - (len(methods) - 1) / 2) * step for c in g["column"]]
        ax.hlines(ys, g["ours"], g["paper"], color=colour, lw=1, alpha=0.5)
        ax.scatter(g["ours"], ys, color=colour, s=28, label=f"{method}: ours")
        ax.scatter(g["paper"], ys, facecolors="none", edgecolors=colour, s=28)
    ax.scatter([], [], facecolors="none", edgecolors="grey", s=28, label="hollow: the paper's")
    ax.set_yticks(range(len(columns)), [_row_label(points, c) for c in columns])
    ax.invert_yaxis()
    ax.set_xlim(-2, 102)
    ax.set_xlabel("success rate (%): filled ours, hollow the paper's (same scale)")
    ax.set_title(title, fontsize=10)
    # the legend beside the axes, where it covers no marker
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return save_figure(fig, path, subtitle)
