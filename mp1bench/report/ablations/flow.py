"""The flow-ratio ablation beside the paper's two readings of its ratio: the sentence on which
reading the measured ends support, and the figure of success against the share of r = t."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import paper, plots
from mp1bench.report import tables as tb
from mp1bench.report.ablations.compare import Comparison, pm

READINGS = (  # the paper's ratio under each reading, from the share of r = t rows
    ("paper, ratio = share", lambda s: s),
    ("paper, ratio = 1 − share", lambda s: 1 - s),
)


def _paper_flow_ends() -> tuple[float, float]:
    """Return the paper's flow-ratio averages at ratio 0 and at ratio 1 (NaN where absent)."""
    at = [
        paper.paper_value("flow_ratio", paper.flow_ratio_label(r) or "", "average")
        for r in (0.0, 1.0)
    ]
    return tuple(v[0] if v else math.nan for v in at)  # type: ignore[return-value]


def flow_collapse() -> float:
    """Return the paper's flow-ratio collapse: its average at ratio 0 minus at ratio 1."""
    at0, at1 = _paper_flow_ends()
    return at0 - at1


def flow_reading(c: Comparison) -> str:
    """Return the sentence on which reading of the paper's flow ratio the measured ends
    support (`c`: the lower share end minus the higher)."""
    collapse = flow_collapse()
    head = (
        f"The paper's flow-ratio table collapses at one end, by {collapse:.0f} points. Read as "
        "the code reads it (ratio = share of r = t) the collapse is at share 1, all rows "
        "r = t; read as the text says (ratio = share of r ≠ t), at share 0."
    )
    if not c.tasks:
        return f"{head} No run at both ends yet."
    ours = f"Ours: {c.name} = {pm(c)} points over {len(c.tasks)} tasks"
    if not c.interval:
        return f"{head} {ours}, too few for an interval: this cannot tell the readings apart."
    if c.lo <= 0 <= c.hi:
        return (
            f"{head} {ours}, an interval that includes 0: {_seed_words(c)} cannot tell the "
            f"readings apart.{_collapse_size(c, collapse)}"
        )
    which = "the code's reading (ratio = share)" if c.lo > 0 else "the text's reading"
    end = "share 1" if c.lo > 0 else "share 0"
    if max(c.levels) < collapse:  # no end high enough to fall that far: compare the depth
        return f"{head} {ours}: lower at {end}, the direction of {which}. {_depth(c, collapse)}."
    size = abs(c.lo if c.lo > 0 else c.hi)  # the interval's end nearer 0
    like = (
        "a collapse like the paper's"
        if size >= collapse / 2
        else f"lower, but no collapse like the paper's {collapse:.0f} points"
    )
    return f"{head} {ours}: lower at {end}, the direction of {which}; {like}."


def _depth(c: Comparison, collapse: float) -> str:
    """Return how far the measured higher end falls, beside how far the paper's does."""
    up, down = c.levels if c.lo > 0 else c.levels[::-1]
    p_up, p_down = sorted(_paper_flow_ends(), reverse=True)
    return (
        f"It falls from {up:.0f}% to {down:.0f}%, losing {1 - down / up:.0%} of the higher "
        f"end's success, where the paper's falls from {p_up:.0f}% to {p_down:.0f}% "
        f"({1 - p_down / p_up:.0%}). No end here is high enough for a {collapse:.0f}-point "
        "drop"
    )


def _seed_words(c: Comparison) -> str:
    return "one seed" if c.seeds < 2 else f"{c.seeds} seeds"


def _collapse_size(c: Comparison, collapse: float) -> str:
    """Return a sentence on whether the paper's collapse, of either sign (+ at share 1 under
    the code's reading, − at share 0 under the text's), lies inside `c`'s interval."""
    if math.isnan(collapse):
        return ""
    inside = [r for r, v in (("code's", collapse), ("text's", -collapse)) if c.lo <= v <= c.hi]
    if not inside:
        top = max(c.levels)
        why = (
            f", but no end here averages more than {top:.0f}%, so a drop that large cannot "
            "happen at this scale: the ends' gap, not its size, is what can be compared"
            if top < collapse
            else ": neither end collapses here as the paper's does"
        )
        return (
            f" The paper's {collapse:.0f}-point collapse lies outside it at either end "
            f"(+{collapse:.0f} under the code's reading, −{collapse:.0f} under the text's){why}."
        )
    which = "either reading" if len(inside) == 2 else f"the {inside[0]} reading"
    return f" The paper's {collapse:.0f}-point collapse under {which} lies inside it."


def flow_figure(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Success against the share of r = t rows (ours), with the paper's averages under both
    readings of its ratio dashed beside."""
    part = agg.sweep(
        tasks[tasks.group == "flow_ratio"],
        lambda r: r["overrides"].get("share_r_equals_t", 0.5),
    )
    if not len(part):
        return "no data (no finished run of the 'flow_ratio' group)"
    part = part.assign(method=part.method.map(label_ours))
    beside = {}
    for name, to_ratio in READINGS:
        pts = []
        for share in sorted(paper.FLOW_RATIO_ROWS):
            label = paper.flow_ratio_label(to_ratio(share)) or ""
            if value := paper.paper_value("flow_ratio", label, "average"):
                pts.append({"x": share, "mean": value[0]})
        beside[name] = pd.DataFrame(pts)
    return plots.sweep_plot(
        part,
        "share of each batch with r = t (the released code's flow_ratio)",
        "Flow ratio: mean success over the tasks run at every share",
        fdir / "flow_ratio.png",
        tb.caption_of("", agg.provenance(df[df.group == "flow_ratio"])),
        beside=beside,
    )


def label_ours(method: str) -> str:
    """Return a method's legend name in the flow figure: the paper's name, marked as ours."""
    return f"{paper.METHOD_LABELS.get(method, method)} (ours)"
