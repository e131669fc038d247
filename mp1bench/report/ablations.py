"""The ablations report: the paper's trained ablations (dispersive loss, flow ratio, number of
demos, CFG form) and the inference-only NFE / DDIM sweeps, each beside what the paper says,
with paired differences over tasks (a Student-t interval and a probability of improvement)
and a summary that says, per claim, whether the runs support it, contradict it or cannot
settle it. Only the experiment's own tables: no Table 1, no inference table."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.stats as sps

from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import paper, plots, stats
from mp1bench.report import tables as tb
from mp1bench.report.collect import collect
from mp1bench.report.figure_defs import success_vs_demos, success_vs_nfe
from mp1bench.report.job import ReportJob
from mp1bench.report.table_defs import DISPERSIVE_ROWS, TABLES, label

GROUP_TABLES = ("dispersive", "flow_ratio", "cfg_form")  # table_defs' ablation layouts
MIN_TASKS = 3  # fewer tasks: no interval, and no verdict
STEP_GROUPS = (("nfe", "NFE"), ("ddim_steps", "DDIM steps"))  # inference-only sweeps


@dataclass(frozen=True)
class Comparison:
    """Runs of X against runs of Y on the tasks both have: per-task differences of seed means
    (points), their mean with a Student-t 95% interval over tasks, on how many tasks X is
    higher, and P(X > Y) with its bootstrap interval."""

    kind: str  # dispersive, flow_ends, cfg_form, demos_gap, demos_trend, steps
    name: str
    claim: str  # what the paper says of it ("" when it says nothing)
    sign: int  # +1: the paper says X > Y, -1: X < Y, 0: no claim
    paper_diff: float | None = None  # the paper's own mean difference, where it prints one
    tasks: tuple[str, ...] = ()
    diffs: tuple[float, ...] = ()
    mean: float = math.nan
    lo: float = math.nan
    hi: float = math.nan
    poi: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    seeds: int = 0
    levels: tuple[float, float] = (math.nan, math.nan)  # mean success of X and of Y, %

    @property
    def interval(self) -> bool:
        return not math.isnan(self.lo)

    @property
    def higher(self) -> str:
        """Return "k / m": on how many tasks X is higher than Y, and on how many lower."""
        return f"{sum(d > 0 for d in self.diffs)} / {sum(d < 0 for d in self.diffs)}"

    def verdict(self) -> str:
        """Return what the runs say of the paper's claim: the interval against 0 (its
        direction), and whether the paper's own difference lies inside it."""
        n = len(self.tasks)
        if not n:
            return "no runs yet"
        if not self.interval:
            return f"cannot settle ({n} task{'s' * (n != 1)}: too few for an interval)"
        if not any(self.diffs):  # a zero-width interval at 0 says nothing of the spread
            level = self.levels[0] if self.levels[0] == self.levels[1] else math.nan
            where = f", both at {level:.0f}%" if level in (0, 100) else ""
            return f"cannot settle (equal on every task{where})"
        paper = ""
        if self.paper_diff is not None:
            inside = self.lo <= self.paper_diff <= self.hi
            paper = f"; the paper's {self.paper_diff:+.1f} is {'in' if inside else 'out'}side"
        if self.lo <= 0 <= self.hi:
            return "cannot settle (the interval includes 0)" + paper
        side = 1 if self.lo > 0 else -1
        if self.kind == "flow_ends":
            return "the code's reading" if side > 0 else "the text's reading"
        if not self.sign:
            return f"X − Y {'>' if side > 0 else '<'} 0 (the paper makes no claim)"
        return ("supports its direction" if side == self.sign else "contradicts it") + paper


def compare(
    x: pd.DataFrame,
    y: pd.DataFrame,
    kind: str,
    name: str,
    claim: str = "",
    sign: int = 0,
    paper_diff: float | None = None,
) -> Comparison:
    """Return the Comparison of the done runs `x` against `y` (run cells of collect)."""
    x, y = x[x.state == "done"], y[y.state == "done"]
    common = sorted(set(x.task) & set(y.task))
    if not common:
        return Comparison(kind, name, claim, sign, paper_diff)
    mx = agg.score_matrix(x[x.task.isin(common)])  # rows: the common tasks, sorted alike
    my = agg.score_matrix(y[y.task.isin(common)])
    rows_x = [r[~np.isnan(r)] for r in mx]
    rows_y = [r[~np.isnan(r)] for r in my]
    diffs = 100 * np.array([a.mean() - b.mean() for a, b in zip(rows_x, rows_y)])
    seeds = min(min(len(r) for r in rows_x), min(len(r) for r in rows_y))
    n, mean, lo, hi = len(common), float(diffs.mean()), math.nan, math.nan
    if n >= MIN_TASKS:  # t over tasks: a bootstrap of 5-10 tasks is too narrow
        half = sps.t.ppf(0.975, n - 1) * diffs.std(ddof=1) / math.sqrt(n)
        lo, hi = mean - half, mean + half
    point = stats.poi_point(rows_x, rows_y)
    poi = (point, math.nan, math.nan)
    if seeds >= 2:
        poi = stats.probability_of_improvement(mx, my)
    elif n >= agg.MIN_TASKS_TO_RESAMPLE:
        poi = stats.task_bootstrap_poi(mx, my)
    levels = (100 * float(np.mean([r.mean() for r in rows_x])),
              100 * float(np.mean([r.mean() for r in rows_y])))  # fmt: skip
    found = (tuple(common), tuple(diffs), mean, lo, hi, poi, seeds, levels)
    return Comparison(kind, name, claim, sign, paper_diff, *found)


def _cells(df: pd.DataFrame, group: str, variant: str, method: str | None = None) -> pd.DataFrame:
    rows = df[(df.group == group) & (df.variant == variant)]
    return rows if method is None else rows[rows.method == method]


def _ordered(df: pd.DataFrame, group: str) -> list[str]:
    """Return a sweep group's variants ordered by the number after their '='."""
    names = list(dict.fromkeys(df[df.group == group].variant))
    return sorted(names, key=lambda v: float(v.split("=")[-1]))


def _methods(df: pd.DataFrame, group: str) -> list[str]:
    return list(dict.fromkeys(df[df.group == group].method))


def _named(name: str, method: str, methods: list[str]) -> str:
    """Return `name`, prefixed with the method's label when the group has several methods."""
    return name if len(methods) < 2 else f"{label(method)}, {name}"


def _paper_mean_difference(table: str, x: str, y: str) -> float | None:
    """Return the paper's mean over the tasks of table `table` of row x minus row y."""
    rows = paper.load_paper()
    rows = rows[(rows.table == table) & (rows.column != "average")]
    a = rows[rows.method == x].set_index("column")["mean"]
    b = rows[rows.method == y].set_index("column")["mean"]
    both = a.index.intersection(b.index)
    return float((a[both] - b[both]).mean()) if len(both) else None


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


def comparisons(df: pd.DataFrame, reference: str | None) -> list[Comparison]:
    """Return every paired comparison the experiment's groups allow, in the report's order."""
    out = []
    on, off = DISPERSIVE_ROWS["on"], DISPERSIVE_ROWS["off"]
    gain = _paper_mean_difference("dispersive", on, off)
    methods = _methods(df, "dispersive")
    for m in methods:
        out.append(
            compare(
                _cells(df, "dispersive", "on", m),
                _cells(df, "dispersive", "off", m),
                "dispersive",
                _named("dispersive loss: on − off", m, methods),
                f"improves all ten tasks, by {gain:+.1f} points on average",
                +1,
                gain,
            )
        )
    shares, methods = _ordered(df, "flow_ratio"), _methods(df, "flow_ratio")
    for m in methods if len(shares) >= 2 else []:
        out.append(
            compare(
                _cells(df, "flow_ratio", shares[0], m),
                _cells(df, "flow_ratio", shares[-1], m),
                "flow_ends",
                _named(f"flow ratio ends: {shares[0]} − {shares[-1]}", m, methods),
                f"one end collapses, by {flow_collapse():.0f} points; which end depends on the "
                "reading",
            )
        )
    methods = _methods(df, "cfg_form")
    for m in methods:
        out.append(
            compare(
                _cells(df, "cfg_form", "learned_null", m),
                _cells(df, "cfg_form", "released", m),
                "cfg_form",
                _named("CFG form: learned_null − released", m, methods),
            )
        )
    demos, methods = _ordered(df, "demos"), _methods(df, "demos")
    for other in (m for m in methods if reference in methods and m != reference):
        for v in demos:
            out.append(
                compare(
                    _cells(df, "demos", v, reference),
                    _cells(df, "demos", v, other),
                    "demos_gap",
                    f"{v}: {label(reference)} − {label(other)}",
                    f"{label(reference)} beats {label(other)}, most with few demos",
                    +1,
                )
            )
    for m in methods if len(demos) >= 2 else []:
        out.append(
            compare(
                _cells(df, "demos", demos[-1], m),
                _cells(df, "demos", demos[0], m),
                "demos_trend",
                f"{label(m)}: {demos[-1]} − {demos[0]}",
                "success rises with the number of demos",
                +1,
            )
        )
    for group, _what in STEP_GROUPS:
        steps = _ordered(df, group)
        for m in _methods(df, group) if len(steps) >= 2 else []:
            out.append(
                compare(
                    _cells(df, group, steps[-1], m),
                    _cells(df, group, steps[0], m),
                    "steps",
                    f"{label(m)}: {steps[-1]} − {steps[0]}",
                )
            )
    return out


def _pm(c: Comparison) -> str:
    if not c.tasks:
        return tb.MISSING
    return f"{c.mean:+.1f} [{c.lo:+.1f}, {c.hi:+.1f}]" if c.interval else f"{c.mean:+.1f}"


def _poi_text(c: Comparison) -> str:
    if not c.tasks:
        return "—"
    p, lo, hi = c.poi
    return f"{p:.2f} [{lo:.2f}, {hi:.2f}]" if not math.isnan(lo) else f"{p:.2f}"


def comparison_table(comps: list[Comparison]) -> pd.DataFrame:
    """Return one row per comparison: tasks, mean difference [CI], P(X > Y), claim, verdict."""
    return pd.DataFrame(
        [
            {
                "Comparison (X − Y)": c.name,
                "Tasks": len(c.tasks),
                "Tasks X higher / lower": c.higher if c.tasks else "—",
                "Mean difference, points [95% CI]": _pm(c),
                "P(X > Y)": _poi_text(c),
                "The paper says": c.claim or "—",
                "Verdict": c.verdict(),
            }
            for c in comps
        ],
        columns=[
            "Comparison (X − Y)",
            "Tasks",
            "Tasks X higher / lower",
            "Mean difference, points [95% CI]",
            "P(X > Y)",
            "The paper says",
            "Verdict",
        ],
    )


def _paper_task_difference(group: str, x: str, y: str, task: str) -> float | None:
    """Return the paper's row x minus row y on `task` where it prints both (the dispersive
    table, its rows named by DISPERSIVE_ROWS), else None."""
    if group != "dispersive":
        return None
    a = paper.paper_value(group, DISPERSIVE_ROWS.get(x, ""), task)
    b = paper.paper_value(group, DISPERSIVE_ROWS.get(y, ""), task)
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
        pdiff = _paper_task_difference(group, x, y, task)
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
        for v in _ordered(tasks, "demos"):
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
    ours = f"Ours: {c.name} = {_pm(c)} points over {len(c.tasks)} tasks"
    if not c.interval:
        return f"{head} {ours}, too few for an interval: this cannot tell the readings apart."
    if c.lo <= 0 <= c.hi:
        return (
            f"{head} {ours}, an interval that includes 0: {_seed_words(c)} cannot tell the "
            f"readings apart.{_collapse_size(c, collapse)}"
        )
    which = "the code's reading (ratio = share)" if c.lo > 0 else "the text's reading"
    end = "share 1" if c.lo > 0 else "share 0"
    size = abs(c.lo if c.lo > 0 else c.hi)  # the interval's end nearer 0
    like = (
        "a collapse like the paper's"
        if size >= collapse / 2
        else f"lower, but no collapse like the paper's {collapse:.0f} points"
    )
    if max(c.levels) < collapse:  # no end high enough to fall that far: compare the depth
        up, down = c.levels if c.lo > 0 else c.levels[::-1]
        p_up, p_down = sorted(_paper_flow_ends(), reverse=True)
        like = (
            f"It falls from {up:.0f}% to {down:.0f}%, losing {1 - down / up:.0%} of the higher "
            f"end's success, where the paper's falls from {p_up:.0f}% to {p_down:.0f}% "
            f"({1 - p_down / p_up:.0%}). No end here is high enough for a {collapse:.0f}-point "
            "drop"
        )
        return f"{head} {ours}: lower at {end}, the direction of {which}. {like}."
    return f"{head} {ours}: lower at {end}, the direction of {which}; {like}."


def _seed_words(c: Comparison) -> str:
    return "one seed" if c.seeds < 2 else f"{c.seeds} seeds"


def _flow_figure(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> Path | str:
    """Success against the share of r = t rows (ours), with the paper's averages under both
    readings of its ratio dashed beside."""
    part = agg.sweep(
        tasks[tasks.group == "flow_ratio"],
        lambda r: r["overrides"].get("share_r_equals_t", 0.5),
    )
    if not len(part):
        return "no data (no finished run of the 'flow_ratio' group)"
    part = part.assign(method=part.method.map(label) + " (ours)")
    ratios = sorted(paper.FLOW_RATIO_ROWS)
    beside = {}
    for name, to_ratio in (
        ("paper, ratio = share", lambda s: s),
        ("paper, ratio = 1 − share", lambda s: 1 - s),
    ):
        pts = []
        for share in ratios:
            value = paper.paper_value(
                "flow_ratio", paper.flow_ratio_label(to_ratio(share)) or "", "average"
            )
            if value:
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


def _paper_diffs(c: Comparison) -> tuple[float | None, ...]:
    """Return the paper's per-task difference for `c`'s tasks (the dispersive table prints
    both rows; the other comparisons have none)."""
    if c.kind != "dispersive":
        return ()
    return tuple(_paper_task_difference("dispersive", "on", "off", t) for t in c.tasks)


PAIRED_GROUPS = {"dispersive": "dispersive", "flow_ends": "flow_ratio", "cfg_form": "cfg_form"}


def _paired_figure(
    comps: list[Comparison], tasks: pd.DataFrame, prov: str, fdir: Path
) -> Path | str:
    """Draw the per-task differences of the trained two-variant comparisons, each group's
    tasks in the experiment file's order, the paper's beside where it prints them."""
    shown = [c for c in comps if c.tasks and c.kind in PAIRED_GROUPS]
    if not shown:
        return "no data (no task has runs of both variants)"
    panels = []
    for c in shown:
        order = dict.fromkeys(tasks[tasks.group == PAIRED_GROUPS[c.kind]].task)
        rank = {t: i for i, t in enumerate(order)}
        at = sorted(range(len(c.tasks)), key=lambda i: (rank.get(c.tasks[i], len(rank)), i))
        pd_ = _paper_diffs(c)
        panels.append(
            plots.Paired(
                c.name,
                [c.tasks[i] for i in at],
                [c.diffs[i] for i in at],
                c.mean,
                c.lo,
                c.hi,
                [pd_[i] for i in at] if pd_ else (),
            )
        )
    return plots.paired_differences(
        panels,
        "Per-task differences (points) and their mean with a 95% interval over tasks",
        fdir / "paired.png",
        prov,
    )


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


def summary_lines(df: pd.DataFrame, tasks: pd.DataFrame, comps: list[Comparison]) -> list[str]:
    """Return the report's opening summary, one line per ablation (computed from the runs)."""
    trained = df[df.runtime.map(lambda r: not r)]
    done = trained[trained.state == "done"]
    seeds = sorted(set(done.seed))
    eps = sorted(set(done.eval_episodes.dropna().astype(int)))
    lines = [
        "## Summary",
        "",
        f"- Runs: {len(done)} of {len(trained)} training cells done (seeds {seeds or '-'}, "
        f"{', '.join(map(str, eps)) or '-'} episodes per evaluation); each group's default "
        "variant is the plain training run, shared with Table 1.",
    ]
    prov = agg.provenance(done) if len(done) else {"profiles": [], "epochs": []}
    if any(tb.is_reduced(p) for p in prov["profiles"]):
        lines.append(
            f"- Scale: the {', '.join(map(str, prov['profiles']))} profile trains "
            f"{', '.join(map(str, prov['epochs']))} epochs, a fraction of the paper's, and the "
            "scaling report (`make scaling`) finds MP1 still improving well past the cpu "
            "profile's budget. An effect measured here is one early in training, which the "
            "paper's converged runs need not share."
        )
    for c in comps:
        if c.kind in ("dispersive", "cfg_form", "demos_trend", "steps") and not c.tasks:
            lines.append(f"- {c.name}: no task has runs of both yet.")
        elif c.kind in ("dispersive", "cfg_form", "demos_trend", "steps"):
            what = c.claim or "no such ablation"
            lines.append(
                f"- {c.name}: {_pm(c)} points over {len(c.tasks)} tasks (X higher / lower on "
                f"{c.higher}), P(X > Y) {_poi_text(c)}. The paper: {what}. "
                f"Verdict: {c.verdict()}."
            )
        elif c.kind == "flow_ends":
            lines.append(f"- Flow ratio: {flow_reading(c)}")
    gaps = [c for c in comps if c.kind == "demos_gap" and c.tasks]
    if gaps:
        counts = [c.name.split(":")[0].split("=")[-1] for c in gaps]
        text = ", ".join(f"{n} demos {_pm(c)}" for n, c in zip(counts, gaps))
        verdicts = [c.verdict() for c in gaps]
        said = (
            f"{verdicts[0]} at every number of demos"
            if len(set(verdicts)) == 1
            else "; ".join(f"{n} demos: {v}" for n, v in zip(counts, verdicts))
        )
        lines.append(
            f"- Demos, {gaps[0].name.split(': ')[1]} at each number of demos: {text} points. "
            f"The paper: {gaps[0].claim}. Verdict: {said}."
        )
    if not comps:
        lines.append("- No ablation group has runs yet.")
    lines += [
        f"- How sure: {'one seed' if len(seeds) <= 1 else f'{len(seeds)} seeds'}, "
        f"{', '.join(map(str, eps)) or '-'} episodes per evaluation. Intervals are Student-t "
        "95% over the tasks (a bootstrap of 5 to 10 tasks is too narrow); one that includes 0 "
        "leaves the ablation unsettled here, and the verdict says so rather than read the sign "
        "of a mean. A verdict judges a claim's direction; whether the paper's own difference "
        "lies inside the interval is said beside it.",
        "",
    ]
    return lines


@dataclass(frozen=True)
class Section:
    """One table of the report: its file name, layout, title, caption text, the cells its
    provenance counts, and a sentence shown under it."""

    name: str
    table: pd.DataFrame
    title: str
    caption: str
    cells: pd.DataFrame
    after: str = ""


def sections(
    df: pd.DataFrame, tasks: pd.DataFrame, comps: list[Comparison], reference: str | None
) -> list[Section]:
    """Return the report's tables, those of groups the experiment lacks left out."""
    has = set(df.group)
    out = [
        Section(
            "comparisons",
            comparison_table(comps),
            "Paired comparisons: X − Y per task, averaged over the tasks both have",
            "Student-t 95% interval of the mean of the per-task differences (none under "
            f"{MIN_TASKS} tasks); P(X > Y) is the probability that a run of X beats one of Y on "
            "a task (ties one half), averaged over tasks, its interval from 2000 resamplings of "
            "the seeds within tasks (two seeds or more) or of the tasks (one seed, 5 tasks or "
            "more)",
            df.iloc[:0],  # its caption counts every cell of the experiment
        )
    ]
    defs = {t.name: t for t in TABLES}
    ends = [c for c in comps if c.kind == "flow_ends"]
    for name in (g for g in GROUP_TABLES if g in has):
        t = defs[name]
        after = flow_reading(ends[0]) if name == "flow_ratio" and ends else ""
        out.append(
            Section(name, t.build(df, tasks), t.title, t.caption, df[df.group == name], after)
        )
    for group, x, y in (("dispersive", "on", "off"), ("cfg_form", "learned_null", "released")):
        if group in has:
            out.append(
                Section(
                    f"{group}_per_task",
                    per_task_difference(tasks, group, x, y),
                    f"{defs[group].title.split(' (')[0]}: per-task difference",
                    "seed means; the paper's difference is of its two printed rows",
                    df[df.group == group],
                )
            )
    if "demos" in has:
        out.append(
            Section(
                "demos",
                demos_table(tasks),
                "Ablation: number of demos (success %)",
                "the paper's figure prints no numbers in its source (an empty \\includegraphics); "
                "its text: success rises with the number of demos, and the paper's method beats "
                "the other, most with few demos",
                df[df.group == "demos"],
            )
        )
    nfe = bp.nfe_table(tasks)
    if len(nfe):
        out.append(
            Section(
                "nfe_ddim",
                nfe,
                "Success (%) vs NFE / DDIM steps: re-evaluations of the Table 1 weights",
                "mean over tasks of one re-evaluation of each run's final weights",
                df[df.group.isin(["nfe", "ddim_steps"])],
            )
        )
    return out


def build_ablations_report(job: ReportJob) -> Path:
    """Write the ablations report's tables, figures and REPORT.md into `job.out_dir` (built aside
    by the caller); return REPORT.md's path."""
    exp, experiment, root, out_dir = job.exp, job.experiment, job.root, job.out_dir
    df = collect(experiment, root, job.profile, job.seeds)
    reference = exp.get("reference")
    tasks = agg.per_task(df)
    tdir, fdir = out_dir / "tables", out_dir / "figures"
    tdir.mkdir(parents=True, exist_ok=True)
    tasks.to_csv(tdir / "cells.csv", index=False)
    comps = comparisons(df, reference)
    prov = agg.provenance(df)
    lines = [f"# Report: {exp['name']}", "", tb.caption_of(f"Experiment {exp['name']}", prov), ""]
    summary = summary_lines(df, tasks, comps)
    lines += summary + [f"- note: {n}" for n in exp.get("notes", [])] + ["", "## Tables", ""]
    (tdir / "summary.md").write_text("\n".join(summary[2:]).strip() + "\n")  # for the README
    for sec in sections(df, tasks, comps, reference):
        if len(sec.cells) and (sec.cells.state == "missing").all():
            n = len(sec.cells)
            lines += [f"### {sec.title}", "", f"No run of it is done yet ({n} cells).", ""]
            continue
        cells_prov = agg.provenance(sec.cells) if len(sec.cells) else prov
        caption = tb.caption_of(sec.title, cells_prov, sec.caption)
        tb.write_table(sec.table, sec.name, caption, tdir)
        lines += [f"### {sec.title}", "", tb.to_markdown(sec.table, caption)]
        lines += [sec.after, ""] if sec.after else []
        files = ", ".join(f"`tables/{sec.name}.{ext}`" for ext in ("md", "tex", "csv"))
        lines += [f"Files: {files}", ""]
    figures = {
        "paired differences": _paired_figure(comps, tasks, tb.caption_of("", prov), fdir),
        "flow ratio": _flow_figure(df, tasks, fdir),
        "success vs demos": success_vs_demos(df, tasks, fdir),
        "success vs NFE / DDIM steps": success_vs_nfe(df, tasks, fdir),
    }
    lines += ["## Figures", ""]
    for name, res in figures.items():
        body = f"![{name}](figures/{res.name})" if isinstance(res, Path) else res
        lines += [f"### {name}", "", body, ""]
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(lines))
    return report
