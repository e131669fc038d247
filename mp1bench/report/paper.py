"""The paper's published numbers, tables' layout and claims, read from the packaged data
(mp1bench/paper_data: paper.csv, transcribed from its LaTeX tables, layout.toml and
claims.toml)."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import pandas as pd

from mp1bench.errors import UserError
from mp1bench.paper_data import ABSENT_SUITES as ABSENT_SUITES  # re-exported: the report's view
from mp1bench.paper_data import CLAIMS, LAYOUT, PAPER_CSV

TABLE1 = LAYOUT["table1"]
TASK_COLUMNS: tuple[str, ...] = tuple(TABLE1["task_columns"])  # one task each
GROUP_COLUMNS: tuple[str, ...] = tuple(TABLE1["group_columns"])  # a catalogue difficulty each
TABLE1_COUNTS: dict[str, int] = dict(TABLE1["counts"])
COLUMN_LABELS: dict[str, str] = dict(LAYOUT["labels"]["columns"])
METHOD_LABELS: dict[str, str] = dict(LAYOUT["labels"]["methods"])
NFE_TEXT: dict[str, str] = dict(LAYOUT.get("nfe_text", {}))
ABLATIONS: dict[str, dict] = dict(LAYOUT.get("ablations", {}))
# an ablation table's printed row of each of our variants, by group ({} where it has none)
ABLATION_ROWS: dict[str, dict[str, str]] = {
    g: dict(a.get("rows", {})) for g, a in ABLATIONS.items()
}
# the flow-ratio ablation's row labels as printed, by the paper's ratio
FLOW_RATIO_ROWS: dict[float, str] = {
    float(r): text for r, text in ABLATIONS["flow_ratio"]["ratio_rows"].items()
}


@lru_cache(maxsize=4)
def load_paper(path: str | None = None) -> pd.DataFrame:
    """Return paper_data/paper.csv (table, method, column, mean, std, unit, note); raise UserError
    if it is missing."""
    p = Path(path) if path else PAPER_CSV
    if not p.exists():
        raise UserError(f"the paper's numbers {p} are missing")
    raw = pd.read_csv(p, dtype=str, keep_default_na=False)
    raw["printed"] = [m if not s else f"{m}±{s}" for m, s in zip(raw["mean"], raw["std"])]
    for col in ("mean", "std"):
        raw[col] = pd.to_numeric(raw[col].replace("", None), errors="coerce")
    return raw


def paper_value(table: str, method: str, column: str) -> tuple[float, float] | None:
    """Return the paper's (mean, std) of one cell, or None when the paper has no such cell."""
    df = load_paper()
    hit = df[(df.table == table) & (df.method == method) & (df.column == column)]
    if hit.empty or (isinstance(hit.iloc[0]["mean"], float) and math.isnan(hit.iloc[0]["mean"])):
        return None
    return float(hit.iloc[0]["mean"]), float(hit.iloc[0]["std"] or 0.0)


def paper_text(table: str, method: str | None, column: str) -> str | None:
    """Return the paper's cell as printed ("88.2±1.1"), or None when it has no number there."""
    df = load_paper()
    hit = df[(df.table == table) & (df.method == method) & (df.column == column)]
    return hit.iloc[0]["printed"] or None if len(hit) else None


def paper_note(table: str, method: str | None, column: str) -> str:
    """Return the transcription note of the paper's cell ("" when it has none)."""
    df = load_paper()
    hit = df[(df.table == table) & (df.method == method) & (df.column == column)]
    return str(hit.iloc[0]["note"]) if len(hit) else ""


def flow_ratio_label(paper_ratio: float) -> str | None:
    """Return the paper's row label for its flow ratio `paper_ratio`, or None."""
    for ratio, label in FLOW_RATIO_ROWS.items():
        if abs(ratio - paper_ratio) < 1e-9:
            return label
    return None


def claim(name: str) -> dict:
    """Return the paper's claim `name` (claims.toml: says, sign, readings); raise UserError
    naming the known claims for any other."""
    if name not in CLAIMS:
        raise UserError(f"no paper claim named {name!r}: the claims are {', '.join(CLAIMS)}")
    return CLAIMS[name]
