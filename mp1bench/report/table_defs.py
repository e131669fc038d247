"""The report's tables, declared as data: each `TableDef` names its title, caption, which
cells its provenance line counts (`cells`) and the function that lays it out. The ablation
tables are one shape, `Ablation` (which group, which default variants and columns, what the
paper says beside each cell). Numbers come from `aggregate.py`; drawing is `tables.py`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pandas as pd

from mp1bench import registry
from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import paper
from mp1bench.report import tables as tb

label = bp.label  # the paper's name of a method (one definition, beside_paper.py)


def main_tasks(tasks: pd.DataFrame) -> pd.DataFrame:
    """Return the per-task cells of the plain training runs (no variant, no runtime)."""
    return tasks[tasks.variant.eq("default") & tasks.runtime.map(lambda r: not r)]


def dedup(tasks: pd.DataFrame) -> pd.DataFrame:
    return tasks.drop_duplicates(["method", "task"], keep="first")


def harness_methods() -> list[str]:
    """Return the paper's methods that are registered policies here (in the paper's order)."""
    names = set(registry.POLICIES.names())
    return [m for m in paper.METHOD_LABELS if m in names]


@dataclass(frozen=True)
class TableDef:
    """One table: `build(df, tasks)` lays it out; `cells` picks the run cells its caption's
    provenance counts ("all", "main": the plain training runs, or "group": its own group)."""

    name: str
    title: str
    caption: str
    build: Callable[[pd.DataFrame, pd.DataFrame], pd.DataFrame]
    cells: str = "all"

    def provenance_cells(self, df: pd.DataFrame) -> pd.DataFrame:
        if self.cells == "group":
            return df[df.group == self.name]
        return agg.main_rows(df) if self.cells == "main" else df


def table1(main: pd.DataFrame, value: str, spread: str, table: str) -> pd.DataFrame:
    """Return Table 1's layout (success or inference ms) with the paper's value in every cell."""
    ours = agg.by_method(dedup(main), value, spread) if len(main) else {}
    harness = harness_methods()
    methods = list(paper.METHOD_LABELS) if table == "table1" else harness
    methods += [m for m in ours if m not in methods]
    rows = []
    for m in methods:
        row: dict[str, Any] = {"Method": label(m)}
        nfe = main[(main.method == m) & main.nfe.notna()].nfe if len(main) else pd.Series([])
        pn = paper.paper_text(table, m, "nfe") or paper.NFE_TEXT.get(m)
        row["NFE"] = (f"{int(nfe.iloc[0])}" if len(nfe) else "—") + (f" (paper {pn})" if pn else "")
        for col in agg.TABLE1_COUNTS:
            p = paper.paper_text(table, m, col)
            if m not in harness and m not in ours:
                row[paper.COLUMN_LABELS[col]] = f"not in harness (paper {p})"
            else:
                row[paper.COLUMN_LABELS[col]] = tb.cell(ours.get(m, {}).get(col), p)
        rows.append(row)
    return pd.DataFrame(rows)


def _over_seeds(std: float, seeds: int) -> float | None:
    """Return a std over seeds, or None over one seed (the mean alone is printed)."""
    return std if seeds > 1 else None


def per_task_table(_df: pd.DataFrame, tasks: pd.DataFrame) -> pd.DataFrame:
    """Return one row per task cell with the seed mean±std and the Wilson interval."""
    rows = []
    for _, t in tasks.iterrows():
        done = t["n_done"] > 0

        final_n = t["final_n"]
        step = t.get("success_step")
        rows.append(
            {
                "Group": t["group"],
                "Variant": t["variant"],
                "Method": label(t["method"]),
                "Task": t["task"],
                "Difficulty": t["difficulty"],
                "Seeds": f"{t['n_done']}/{t['n_seeds']}",
                "Top-5 success %": tb.fmt_pm(t["mean"], _over_seeds(t["std"], t["n_done"]))
                if done
                else tb.MISSING,
                "Final eval episodes": f"{t['final_k']}/{final_n}" if final_n else "—",
                "Wilson 95% %": (
                    f"[{t['wilson_lo']:.1f}, {t['wilson_hi']:.1f}]" if final_n else "—"
                ),
                "Success step (final, median)": f"{step:.0f}" if pd.notna(step) else "—",
                "Infer ms": tb.fmt_pm(t["infer_ms"], _over_seeds(t["infer_std"], t["n_done"]), 2)
                if done
                else "—",
                "Note": t["detail"],
            }
        )
    return pd.DataFrame(rows)


def iqm_table(df: pd.DataFrame, _tasks: pd.DataFrame) -> pd.DataFrame:
    """Return IQM [bootstrap CI] per method and P(reference > method) of the plain training
    runs (the reference: the experiment's, in `df.attrs["reference"]`)."""
    ref = df.attrs.get("reference")
    poi_col = f"P({label(ref)} > method)" if ref else "P(improvement)"
    main_cells = agg.main_rows(df)
    iqm = agg.iqm_by_method(main_cells) if len(main_cells) else pd.DataFrame()
    rows = []
    for _, r in iqm.iterrows():
        poi = (
            agg.improvement(main_cells, ref, r["method"])
            if ref and r["method"] != ref and ref in set(iqm.method)
            else None
        )
        one = r["seeds"] < 2
        if poi and one:
            p_txt = f"{poi[0]:.2f} [no interval: 1 seed per task]"
        else:
            p_txt = f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]" if poi else "—"
        rows.append(
            {
                "Method": label(r["method"]),
                "Tasks": r["tasks"],
                "Runs": r["runs"],
                "IQM % [95% CI]": f"{r['iqm']:.1f} [{r['lo']:.1f}, {r['hi']:.1f}]"
                if r["lo"] == r["lo"]  # NaN: too few tasks of one seed to resample
                else f"{r['iqm']:.1f} [no interval]",
                "CI resamples": r["interval"],
                poi_col: p_txt,
            }
        )
    return pd.DataFrame(
        rows, columns=["Method", "Tasks", "Runs", "IQM % [95% CI]", "CI resamples", poi_col]
    )


@dataclass(frozen=True)
class Ablation:
    """An ablation table: rows = the group's variants (found in the runs, else `variants`),
    columns = its tasks (found, else the paper's columns of `paper_table`) and Average;
    `row_label(variant)` names a row and `paper_text(tasks, variant, column)` is what the
    paper says beside a cell."""

    group: str
    variants: tuple[str, ...]
    paper_table: str
    row_label: Callable[[str], str] = str
    paper_text: Callable[[pd.DataFrame, str, str], str] = lambda _t, _v, _c: ""

    def __call__(self, _df: pd.DataFrame, tasks: pd.DataFrame) -> pd.DataFrame:
        g = tasks[tasks.group == self.group]
        variants = list(dict.fromkeys(g.variant)) or list(self.variants)
        columns = list(dict.fromkeys(g.task)) or paper_columns(self.paper_table)
        rows = []
        for name in variants:
            v = g[g.variant == name]
            cols = {c: v[v.task == c] for c in columns}
            ours = agg.reduce_columns({**cols, "average": v}, counts={"average": len(columns)})
            row = {"Variant": self.row_label(name)}
            for c in [*columns, "average"]:
                text = tb.cell(ours[c], None) + self.paper_text(tasks, name, c)
                row["Average" if c == "average" else c] = text
            rows.append(row)
        return pd.DataFrame(rows)


def paper_columns(table: str) -> list[str]:
    df = paper.load_paper()
    return [c for c in dict.fromkeys(df[df.table == table].column) if c != "average"]


def _paper_cell(table: str, method: str | None, col: str) -> str:
    return (paper.paper_text(table, method, col) if method else None) or "none"


DISPERSIVE_ROWS = paper.ABLATION_ROWS["dispersive"]  # our variant -> the paper's row


def _dispersive_text(_tasks: pd.DataFrame, variant: str, col: str) -> str:
    method = DISPERSIVE_ROWS.get(variant, "")
    p = paper.paper_text("dispersive", method, col)
    mark = " †" if "swapped" in paper.paper_note("dispersive", method, col) else ""
    return f" (paper {p}{mark})" if p else ""


def _share(tasks: pd.DataFrame, variant: str) -> float:
    """Return the share of r = t rows of a flow_ratio variant (its override, else its name)."""
    rows = tasks[(tasks.group == "flow_ratio") & (tasks.variant == variant)]
    if len(rows):
        return float(rows.iloc[0]["overrides"].get("share_r_equals_t", 0.5))
    return float(variant.split("=")[-1])


def _flow_text(tasks: pd.DataFrame, variant: str, col: str) -> str:
    s = _share(tasks, variant)
    code = _paper_cell("flow_ratio", paper.flow_ratio_label(s), col)
    text = _paper_cell("flow_ratio", paper.flow_ratio_label(1.0 - s), col)
    return f" (paper, ratio=share: {code}; ratio=1-share: {text})"


FLOW_NOTE = (
    "share_r_equals_t is the share of each batch trained with r = t (the released "
    "code's flow_ratio). The paper's text calls its ratio the share with r ≠ t and labels "
    "ratio 0 'r = t'; read literally, share_r_equals_t = 1 - the paper's ratio. Each cell "
    "shows the paper's row under both readings: 'ratio=share' (the code's meaning) and "
    "'ratio=1-share' (the text's meaning); the ends (0 and 1) tell which one the paper's "
    "numbers follow"
)

TABLES = (
    TableDef(
        "table1",
        "Table 1: success rate (%)",
        "Per seed the mean of the 5 best evaluations; per task mean ± std over "
        "seeds; a column is the mean over its tasks, ± the mean of per-task stds; "
        "Average is over the 37 tasks; [k/n tasks] marks a partial column",
        lambda _df, tasks: table1(main_tasks(tasks), "mean", "std", "table1"),
        cells="main",
    ),
    TableDef(
        "inference",
        "Table 2: inference time (ms per action chunk) and NFE",
        "Median per run, then mean ± std over seeds and over tasks as in Table 1",
        lambda _df, tasks: table1(main_tasks(tasks), "infer_ms", "infer_std", "inference"),
        cells="main",
    ),
    TableDef(
        "dispersive",
        "Ablation: dispersive loss (success %)",
        "'off' = -Loss_dis (dispersive=false). † as printed: the paper's Table 1 gives MP1 "
        "adroit-door 69±2 and adroit-pen 58±5, its ablation table 58±5 and 69±2, so door and "
        "pen look swapped there",
        Ablation(
            "dispersive",
            ("on", "off"),
            "dispersive",
            lambda v: f"{v} ({DISPERSIVE_ROWS.get(v, v)})",
            _dispersive_text,
        ),
        cells="group",
    ),
    TableDef(
        "flow_ratio",
        "Ablation: flow ratio (success %)",
        FLOW_NOTE,
        Ablation(
            "flow_ratio",
            tuple(f"share_r_eq_t={s:g}" for s in (0, 0.25, 0.5, 0.75, 1)),
            "flow_ratio",
            paper_text=_flow_text,
        ),
        cells="group",
    ),
    TableDef(
        "cfg_form",
        "Ablation: CFG form (success %)",
        "released = the released code's u(z, t, t | c) guidance branch; "
        "learned_null = the paper's unconditional branch; the paper reports none",
        Ablation("cfg_form", ("released", "learned_null"), "dispersive"),
        cells="group",
    ),
    TableDef(
        "per_task",
        "Per-task results with Wilson intervals",
        "Wilson 95% score interval of the final evaluation's episodes pooled over "
        "seeds (one checkpoint's success; the top-5 score has no binomial interval). Under "
        "the any-step success rule an episode stops at its first success: the success step "
        "is the median step at which the final evaluation's episodes succeeded, and a "
        "stopped episode's reward is its reward up to that step",
        per_task_table,
    ),
    TableDef(
        "iqm",
        "IQM and probability of improvement",
        "IQM of top-5 scores over tasks x seeds with a 95% bootstrap CI (2000 resamplings, "
        "RNG seed 0): of seeds within tasks (stratified) with two seeds or more; with one seed "
        "per task, of the tasks, the uncertainty from which tasks were run ('CI resamples' "
        "says which). P(reference > X), the experiment's reference method against X, averaged "
        "over the tasks both have; with one seed per task it has no interval",
        iqm_table,
        cells="main",
    ),
)
