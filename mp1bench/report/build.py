"""Build an experiment's report: tables (Markdown, LaTeX, CSV), figures (PNG) and REPORT.md."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench.report import aggregate as agg
from mp1bench.report import beside_paper as bp
from mp1bench.report import paper, plots, protocols
from mp1bench.report import tables as tb
from mp1bench.report.collect import collect

log = logging.getLogger(__name__)


def _harness() -> list[str]:
    """Return the paper's methods that are registered policies here (in the paper's order)."""
    from mp1bench import registry

    names = set(registry.POLICIES.names())
    return [m for m in paper.METHOD_LABELS if m in names]


FLOW_NOTE = (
    "share_r_equals_t is the share of each batch trained with r = t (the released "
    "code's flow_ratio). The paper's text calls its ratio the share with r ≠ t and labels "
    "ratio 0 'r = t'; read literally, share_r_equals_t = 1 - the paper's ratio. Each cell "
    "shows the paper's row under both readings: 'ratio=share' (the code's meaning) and "
    "'ratio=1-share' (the text's meaning); the ends (0 and 1) tell which one the paper's "
    "numbers follow"
)


_label = bp.label  # the paper's name of a method (one definition, beside_paper.py)


def _dedup(tasks: pd.DataFrame) -> pd.DataFrame:
    return tasks.drop_duplicates(["method", "task"], keep="first")


def _table1(main: pd.DataFrame, value: str, spread: str, table: str) -> pd.DataFrame:
    """Return Table 1's layout (success or inference ms) with the paper's value in every cell."""
    ours = agg.by_method(_dedup(main), value, spread) if len(main) else {}
    harness = _harness()
    methods = list(paper.METHOD_LABELS) if table == "table1" else harness
    methods += [m for m in ours if m not in methods]
    rows = []
    for m in methods:
        row: dict[str, Any] = {"Method": _label(m)}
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


def _per_task_table(tasks: pd.DataFrame) -> pd.DataFrame:
    """Return one row per task cell with the seed mean±std and the Wilson interval."""
    rows = []
    for _, t in tasks.iterrows():
        done = t["n_done"] > 0
        rows.append(
            {
                "Group": t["group"],
                "Variant": t["variant"],
                "Method": _label(t["method"]),
                "Task": t["task"],
                "Difficulty": t["difficulty"],
                "Seeds": f"{t['n_done']}/{t['n_seeds']}",
                "Top-5 success %": tb.fmt_pm(t["mean"], t["std"]) if done else tb.MISSING,
                "Final eval episodes": f"{t['final_k']}/{t['final_n']}" if t["final_n"] else "—",
                "Wilson 95% %": (
                    f"[{t['wilson_lo']:.1f}, {t['wilson_hi']:.1f}]" if t["final_n"] else "—"
                ),
                "Success step (final, median)": (
                    f"{t['success_step']:.0f}" if pd.notna(t.get("success_step")) else "—"
                ),
                "Infer ms": tb.fmt_pm(t["infer_ms"], t["infer_std"], 2) if done else "—",
                "Note": t["detail"],
            }
        )
    return pd.DataFrame(rows)


def _ablation(
    tasks: pd.DataFrame,
    group: str,
    variants: list[tuple[str, str]],
    columns: list[str],
    paper_text: Any,
) -> pd.DataFrame:
    """Return rows = variants (name, label), columns = tasks + Average, paper text beside."""
    g = tasks[tasks.group == group]
    rows = []
    for name, label in variants:
        v = g[g.variant == name]
        cols = {c: v[v.task == c] for c in columns}
        ours = agg.reduce_columns({**cols, "average": v}, counts={"average": len(columns)})
        row = {"Variant": label}
        for c in [*columns, "average"]:
            row["Average" if c == "average" else c] = tb.cell(ours[c], None) + paper_text(name, c)
        rows.append(row)
    return pd.DataFrame(rows)


def _variants(tasks: pd.DataFrame, group: str, default: list[str]) -> list[str]:
    seen = list(dict.fromkeys(tasks[tasks.group == group].variant))
    return seen or default


def _columns(tasks: pd.DataFrame, group: str, default: list[str]) -> list[str]:
    seen = list(dict.fromkeys(tasks[tasks.group == group].task))
    return seen or default


def _share(tasks: pd.DataFrame, group: str, variant: str) -> float:
    rows = tasks[(tasks.group == group) & (tasks.variant == variant)]
    if len(rows):
        return float(rows.iloc[0]["overrides"].get("share_r_equals_t", 0.5))
    return float(variant.split("=")[-1])


def _paper_cols(table: str) -> list[str]:
    df = paper.load_paper()
    return [c for c in dict.fromkeys(df[df.table == table].column) if c != "average"]


def _tables(df: pd.DataFrame, tasks: pd.DataFrame) -> dict[str, tuple[pd.DataFrame, str, str]]:
    """Return name -> (table, title, extra caption text) of every table of the report."""
    main_cells = agg.main_rows(df)
    main = tasks[tasks.variant.eq("default") & tasks.runtime.map(lambda r: not r)]
    out: dict[str, tuple[pd.DataFrame, str, str]] = {}
    out["table1"] = (
        _table1(main, "mean", "std", "table1"),
        "Table 1: success rate (%)",
        "Per seed the mean of the 5 best evaluations; per task mean ± std over "
        "seeds; a column is the mean over its tasks, ± the mean of per-task stds; "
        "Average is over the 37 tasks; [k/n tasks] marks a partial column",
    )
    out["inference"] = (
        _table1(main, "infer_ms", "infer_std", "inference"),
        "Table 2: inference time (ms per action chunk) and NFE",
        "Median per run, then mean ± std over seeds and over tasks as in Table 1",
    )
    disp = {"on": "MP1", "off": "-Loss_dis"}
    dv = _variants(tasks, "dispersive", ["on", "off"])
    out["dispersive"] = (
        _ablation(
            tasks,
            "dispersive",
            [(v, f"{v} ({disp.get(v, v)})") for v in dv],
            _columns(tasks, "dispersive", _paper_cols("dispersive")),
            lambda v, c: _paren(paper.paper_text("dispersive", disp.get(v, ""), c)),
        ),
        "Ablation: dispersive loss (success %)",
        "'off' = -Loss_dis (dispersive=false)",
    )
    fv = _variants(tasks, "flow_ratio", [f"share_r_eq_t={s:g}" for s in (0, 0.25, 0.5, 0.75, 1)])

    def flow_text(v: str, c: str) -> str:
        s = _share(tasks, "flow_ratio", v)
        code = _cell_of("flow_ratio", paper.flow_ratio_label(s), c)
        text = _cell_of("flow_ratio", paper.flow_ratio_label(1.0 - s), c)
        return f" (paper, ratio=share: {code}; ratio=1-share: {text})"

    out["flow_ratio"] = (
        _ablation(
            tasks,
            "flow_ratio",
            [(v, v) for v in fv],
            _columns(tasks, "flow_ratio", _paper_cols("flow_ratio")),
            flow_text,
        ),
        "Ablation: flow ratio (success %)",
        FLOW_NOTE,
    )
    cv = _variants(tasks, "cfg_form", ["released", "learned_null"])
    out["cfg_form"] = (
        _ablation(
            tasks,
            "cfg_form",
            [(v, v) for v in cv],
            _columns(tasks, "cfg_form", _paper_cols("dispersive")),
            lambda v, c: "",
        ),
        "Ablation: CFG form (success %)",
        "released = the released code's u(z, t, t | c) guidance branch; "
        "learned_null = the paper's unconditional branch; the paper reports none",
    )
    out["per_task"] = (
        _per_task_table(tasks),
        "Per-task results with Wilson intervals",
        "Wilson 95% score interval of the final evaluation's episodes pooled over "
        "seeds (one checkpoint's success; the top-5 score has no binomial interval). Under "
        "the any-step success rule an episode stops at its first success: the success step "
        "is the median step at which the final evaluation's episodes succeeded, and a "
        "stopped episode's reward is its reward up to that step",
    )
    out["iqm"] = (
        _iqm_table(main_cells),
        "IQM and probability of improvement",
        "IQM of top-5 scores over tasks x seeds with a stratified bootstrap 95% CI "
        "(2000 resamplings of seeds within tasks, RNG seed 0); P(MP1 > X) averaged "
        "over the tasks both have. With one seed per task there is nothing to resample and no "
        "interval is given: read the per-task Wilson intervals, which show how wide 10-20 "
        "episodes leave each number",
    )
    return out


def _paren(p: str | None) -> str:
    return f" (paper {p})" if p else ""


def _cell_of(table: str, method: str | None, col: str) -> str:
    return (paper.paper_text(table, method, col) if method else None) or "none"


def _iqm_table(main_cells: pd.DataFrame) -> pd.DataFrame:
    iqm = agg.iqm_by_method(main_cells) if len(main_cells) else pd.DataFrame()
    rows = []
    for _, r in iqm.iterrows():
        poi = (
            agg.improvement(main_cells, "mp1", r["method"])
            if r["method"] != "mp1" and "mp1" in set(iqm.method)
            else None
        )
        one = r["seeds"] < 2
        ci = "no interval: 1 seed per task" if one else f"{r['lo']:.1f}, {r['hi']:.1f}"
        if poi and one:
            p_txt = f"{poi[0]:.2f} [no interval: 1 seed per task]"
        else:
            p_txt = f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]" if poi else "—"
        rows.append(
            {
                "Method": _label(r["method"]),
                "Tasks": r["tasks"],
                "Runs": r["runs"],
                "IQM %": f"{r['iqm']:.1f} [{ci}]",
                "P(MP1 > method)": p_txt,
            }
        )
    return pd.DataFrame(rows, columns=["Method", "Tasks", "Runs", "IQM %", "P(MP1 > method)"])


def _figures(df: pd.DataFrame, tasks: pd.DataFrame, fdir: Path) -> dict[str, Path | str]:
    """Draw every figure whose data exists; return name -> path, or a "no data" reason."""
    out: dict[str, Path | str] = {}
    main_cells = agg.main_rows(df)
    main = _dedup(tasks[tasks.variant.eq("default") & tasks.runtime.map(lambda r: not r)])
    sub = lambda cells: tb.caption_of("", agg.provenance(cells))  # noqa: E731
    pts = []
    for m, t in main[main.n_done > 0].groupby("method", sort=False):
        red = agg.reduce_columns({"all": t}, "mean", "std")["all"]
        ms = agg.reduce_columns({"all": t}, "infer_ms", "infer_std")["all"]
        pm, ps = (
            paper.paper_value("inference", m, "average"),
            paper.paper_value("table1", m, "average"),
        )
        pts.append(
            {
                "method": _label(m),
                "infer_ms": ms["mean"],
                "success": red["mean"],
                "paper_ms": pm[0] if pm else None,
                "paper_success": ps[0] if ps else None,
            }
        )
    pts_df = pd.DataFrame(pts)
    if len(pts_df) and pts_df.infer_ms.notna().any():
        out["success_vs_time"] = plots.scatter_success_time(
            pts_df[pts_df.infer_ms.notna()], fdir / "success_vs_time.png", sub(main_cells)
        )
    else:
        out["success_vs_time"] = "no data (no finished run of a plain training group)"
    cg = df[(df.group == "curves")] if (df.group == "curves").any() else main_cells
    cur = agg.curves(cg)
    keep = list(dict.fromkeys(cur.task))[:4]
    if len(cur):
        out["learning_curves"] = plots.learning_curves(
            cur[cur.task.isin(keep)],
            fdir / "learning_curves.png",
            sub(cg)
            + (f" First 4 of {len(set(cur.task))} tasks." if len(set(cur.task)) > 4 else ""),
        )
    else:
        out["learning_curves"] = "no data (no finished run with evaluations)"
    demos = agg.sweep(tasks[tasks.group == "demos"], lambda r: r["overrides"].get("n_demos"))
    out["success_vs_demos"] = (
        plots.sweep_plot(
            demos,
            "number of demonstrations",
            "Success vs number of demos",
            fdir / "success_vs_demos.png",
            sub(df[df.group == "demos"]),
        )
        if len(demos)
        else "no data (no finished run of a 'demos' group)"
    )
    nfe_t = tasks[tasks.group.isin(["nfe", "ddim_steps"])].copy()
    nfe_t["method"] = [
        m + (" (DDIM steps)" if g == "ddim_steps" else "")
        for m, g in zip(nfe_t.method, nfe_t.group)
    ]
    nfe = agg.sweep(nfe_t, lambda r: r["runtime"].get("nfe", r["runtime"].get("ddim_steps")))
    out["success_vs_nfe"] = (
        plots.sweep_plot(
            nfe,
            "NFE (network evaluations per action chunk)",
            "Success vs NFE (final checkpoint)",
            fdir / "success_vs_nfe.png",
            sub(df[df.group.isin(["nfe", "ddim_steps"])]),
            logx=True,
        )
        if len(nfe)
        else "no data (no re-evaluation of an 'nfe' or 'ddim_steps' group)"
    )
    iqm = agg.iqm_by_method(main_cells) if (main_cells.state == "done").any() else pd.DataFrame()
    out["iqm"] = (
        plots.iqm_plot(iqm, fdir / "iqm.png", sub(main_cells))
        if len(iqm)
        else "no data (no finished run of a plain training group)"
    )
    return out


def _beside(
    df: pd.DataFrame, tasks: pd.DataFrame, root: Path, reference: str | None
) -> dict[str, tuple[pd.DataFrame, str, str]]:
    """Return the tables that set the runs beside the paper (see beside_paper.py);
    `reference` is the experiment's reference method (improvement is of it over the others)."""
    out: dict[str, tuple[pd.DataFrame, str, str]] = {}
    main_cells = agg.main_rows(df)
    if (main_cells.state == "done").any():
        out["suite_iqm"] = (
            bp.suite_table(main_cells, reference),
            "Robust statistics per suite: IQM of top-5 success and probability of improvement",
            "95% percentile intervals, 2000 seeded resamples; 'Interval' says which bootstrap",
        )
    nfe = bp.nfe_table(tasks)
    if len(nfe):
        out["nfe_ddim"] = (
            nfe,
            "Success (%) vs NFE / DDIM steps: re-evaluations of the final weights",
            "mean over tasks of one re-evaluation per run (the inference-only variants)",
        )
    lat, source = bp.latency_table(root)
    if len(lat):
        out["latency"] = (
            lat,
            "Inference time: a dedicated `mp1bench latency` run beside the paper's RTX 4090",
            f"ours {source}, untrained weights at the named size; the paper's on an RTX 4090 "
            "at the paper's size: not the same machine, nor the same size",
        )
    return out


def _video_lines(df: pd.DataFrame, out_dir: Path) -> list[str]:
    """Return the report's links to the final evaluation's rollout videos (none: no lines)."""
    import os

    rows = df[df.videos.map(lambda v: isinstance(v, list) and len(v) > 0)]
    if rows.empty:
        return []
    lines = ["## Rollout videos (final evaluation)", ""]
    for _, r in rows.drop_duplicates("run_id").iterrows():
        links = ", ".join(f"[{Path(v).stem}]({os.path.relpath(v, out_dir)})" for v in r.videos)
        lines.append(f"- {_label(r.method)} on {r.task}, seed {r.seed}: {links}")
    return [*lines, ""]


def build_report(
    experiment: str,
    results_root: str | Path | None = None,
    out: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> Path:
    """Write the tables (<out>/tables/*.{md,tex,csv}), figures (<out>/figures/*.png) and
    <out>/REPORT.md of `experiment` (default out: <results>/reports/<name>) and return the path
    of REPORT.md. Raises UserError for an unknown experiment or a corrupt run file."""
    from mp1bench.runner import load_experiment
    from mp1bench.store import results_root as _root

    root = _root(results_root)
    exp = load_experiment(experiment)
    name = exp["name"]
    out_dir = Path(out) if out is not None else root / "reports" / name
    tdir, fdir = out_dir / "tables", out_dir / "figures"
    df = collect(experiment, root, profile, seeds)
    tasks = agg.per_task(df)
    tdir.mkdir(parents=True, exist_ok=True)
    tasks.to_csv(tdir / "cells.csv", index=False)
    prov = agg.provenance(df)
    reference = exp.get("reference")
    main_cells = agg.main_rows(df)
    main = _dedup(tasks[tasks.variant.eq("default") & tasks.runtime.map(lambda r: not r)])
    points, corr = bp.ours_vs_paper(main)
    lines = [f"# Report: {name}", "", tb.caption_of(f"Experiment {name}", prov), ""]
    lines += bp.summary_lines(df, main, reference, corr)
    lines += [f"- note: {n}" for n in exp.get("notes", [])]
    lines += [
        f"- std: population std over seeds (ddof={protocols.DEFAULT_DDOF}); the paper does not "
        "say which std it reports (ddof=1 would be 1.22x larger with 3 seeds).",
        "- score per run: mean of the 5 best evaluation success rates (all when fewer than 5); "
        "NFE / DDIM sweeps are one re-evaluation of the final checkpoint.",
        f"- missing cells: {int((df.state == 'missing').sum())} of {len(df)} grid cells "
        "(shown as '— missing', never dropped).",
        "",
        "## Tables",
        "",
    ]
    for tname, (table, title, extra) in {
        **_tables(df, tasks),
        **_beside(df, tasks, root, reference),
    }.items():
        cells = df
        if tname in ("dispersive", "flow_ratio", "cfg_form"):
            cells = df[df.group == tname]
        elif tname in ("table1", "inference", "iqm"):
            cells = agg.main_rows(df)
        caption = tb.caption_of(title, agg.provenance(cells) if len(cells) else prov, extra)
        tb.write_table(table, tname, caption, tdir)
        lines += [
            f"### {title}",
            "",
            tb.to_markdown(table, caption),
            f"Files: `tables/{tname}.md`, `tables/{tname}.tex`, `tables/{tname}.csv`",
            "",
        ]
    lines += ["## Figures", ""]
    figures = _figures(df, tasks, fdir)
    title = "Ours against the paper" + "".join(
        f"; {k.replace('_', ' ')} {v:.2f}" for k, v in corr.items() if k.endswith("rho")
    )
    sub_text = tb.caption_of("", agg.provenance(main_cells))
    figures["ours_vs_paper"] = (
        plots.ours_vs_paper_plot(points, fdir / "ours_vs_paper.png", sub_text, title)
        if len(points)
        else "no data (no finished run in a column the paper reports)"
    )
    for fname, res in figures.items():
        if isinstance(res, Path):
            lines += [f"### {fname}", "", f"![{fname}](figures/{res.name})", ""]
        else:
            lines += [f"### {fname}", "", res, ""]
    lines += _video_lines(df, out_dir)
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(lines))
    log.info("wrote %s", report)
    return report
