"""Format already-computed numbers into table cells and write tables as Markdown, LaTeX, CSV."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench.errors import UserError
from mp1bench.profiles import load_profile

MISSING = "— missing"
REDUCED = "reduced profile: not comparable to the paper's numbers"


def fmt_pm(mean: float | None, std: float | None, digits: int = 1) -> str:
    """Return "mean±std" with `digits` decimals, "mean" when std is NaN, "—" when mean is."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "—"
    if std is None or (isinstance(std, float) and math.isnan(std)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f}±{std:.{digits}f}"


def cell(ours: dict | None, paper: str | None, digits: int = 1, paper_label: str = "paper") -> str:
    """Return one table cell: our mean±std (the mean alone over one seed; with "[k/n tasks]"
    when partial, "— missing" when absent) followed by "(paper <printed value>)" when the paper
    has the cell."""
    if ours is None or not ours.get("done"):
        text = MISSING
    else:
        one_seed = ours.get("seeds", 2) < 2  # a std over one seed is 0 by construction
        text = fmt_pm(ours["mean"], None if one_seed else ours["std"], digits)
        if ours.get("total") and ours["done"] < ours["total"]:
            text += f" [{ours['done']}/{ours['total']} tasks]"
    return f"{text} ({paper_label} {paper})" if paper else text


def caption_of(title: str, prov: dict, extra: str = "") -> str:
    """Return a caption: title, extra text, and the profile/epochs/episodes/seeds behind it."""
    profiles = prov.get("profiles") or ["?"]
    src = (
        f"Profile {', '.join(map(str, profiles))}; epochs {_join(prov.get('epochs'))}; "
        f"{_join(prov.get('episodes'))} episodes per evaluation; seeds "
        f"{_join(prov.get('seeds'))}; {prov.get('done', 0)}/{prov.get('total', 0)} runs done"
    )
    parts = [title, extra, src]
    if len(prov.get("seeds") or []) == 1:
        parts.append("One seed: means without ± (a std over seeds needs two or more)")
    if any(is_reduced(p) for p in profiles):
        parts.append(REDUCED.capitalize())
    return ". ".join(p.rstrip(".") for p in parts if p) + "."


def is_reduced(profile: str) -> bool:
    """Return whether a profile's numbers are at a reduced scale (unknown profiles are)."""
    try:
        return load_profile(str(profile)).reduced
    except UserError:
        return True


def _join(values: list | None) -> str:
    return ", ".join(str(v) for v in values) if values else "?"


def to_markdown(table: pd.DataFrame, caption: str) -> str:
    """Return the table as a Markdown pipe table under its caption."""
    head = [str(c) for c in table.columns]
    lines = [
        f"**{caption}**",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
    ]
    for _, row in table.iterrows():
        lines.append("| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |")
    return "\n".join(lines) + "\n"


def _tex(text: object) -> str:
    s = str(text)
    for a, b in (
        ("\\", r"\textbackslash{}"),
        ("&", r"\&"),
        ("%", r"\%"),
        ("_", r"\_"),
        ("#", r"\#"),
        ("±", r"$\pm$"),
        ("—", "---"),
        ("≠", r"$\neq$"),
    ):
        s = s.replace(a, b)
    return s


def to_latex(table: pd.DataFrame, caption: str, label: str) -> str:
    """Return the table as a LaTeX tabular inside a table environment with its caption."""
    spec = "l|" + "c" * (len(table.columns) - 1)
    rows = [" & ".join(_tex(v) for v in row) + r" \\" for _, row in table.iterrows()]
    return "\n".join(
        [
            r"\begin{table*}[t]",
            r"\centering",
            r"\resizebox{\linewidth}{!}{",
            rf"\begin{{tabular}}{{{spec}}}",
            r"\toprule",
            " & ".join(_tex(c) for c in table.columns) + r" \\",
            r"\midrule",
            *rows,
            r"\bottomrule",
            r"\end{tabular}}",
            rf"\caption{{{_tex(caption)}}}",
            rf"\label{{tab:{label}}}",
            r"\end{table*}",
            "",
        ]
    )


def write_table(table: pd.DataFrame, name: str, caption: str, out_dir: Path) -> list[Path]:
    """Write `<out_dir>/<name>.{md,tex,csv}` and return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.{ext}" for ext in ("md", "tex", "csv")]
    paths[0].write_text(to_markdown(table, caption))
    paths[1].write_text(to_latex(table, caption, name))
    table.to_csv(paths[2], index=False)
    return paths


def latency_ratios(rows: list[dict[str, Any]], ref: str | None = None) -> dict[str, float]:
    """Return {method: median_ms / median_ms of `ref`} for the rows of one measurement (`ref`
    default: the first row's method, the one the latency run names first)."""
    by = {r["method"]: r["median_ms"] for r in rows}
    ref = ref or (rows[0]["method"] if rows else "")
    if ref not in by:
        return {}
    return {m: v / by[ref] for m, v in by.items()}


def latency_markdown(rows: list[dict[str, Any]], ref: str | None = None) -> str:
    """Return a Markdown table of latency rows, with each method's latency relative to `ref`
    (default: the first row's method)."""
    ref = ref or (rows[0]["method"] if rows else "")
    rel = latency_ratios(rows, ref)
    train = any(r.get("train_step_ms") is not None for r in rows)
    head = [
        "method",
        "size",
        "NFE",
        "params (M)",
        "U-Net (M)",
        "median ms",
        "IQR ms",
        "U-Net fwd ms",
        f"x {ref}",
    ]
    if train:
        head.append("train step ms")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r["method"],
            r["size"],
            str(r["nfe"]),
            f"{r['params_m']:.1f}",
            f"{r['unet_params_m']:.1f}",
            f"{r['median_ms']:.2f}",
            f"{r['iqr_ms']:.2f}",
            f"{r['unet_ms']:.2f}",
            f"{rel[r['method']]:.2f}" if rel else "-",
        ]
        if train:
            ts = r.get("train_step_ms")
            cells.append(f"{ts:.0f} (b{r['train_batch']})" if ts is not None else "-")
        lines.append("| " + " | ".join(cells) + " |")
    if rows:
        r = rows[0]
        lines.append("")
        lines.append(
            f"Device: {r['device']} ({r['device_name']}), {r['threads']} threads, batch "
            f"{r['batch']}, fast path {'on' if r['fast'] else 'off'}, {r['reps']} reps "
            "(methods alternated)."
        )
    return "\n".join(lines)
