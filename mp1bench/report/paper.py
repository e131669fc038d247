"""The paper's published numbers (results/paper.csv, transcribed from its LaTeX tables)."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import pandas as pd

from mp1bench.errors import UserError

PAPER_CSV = Path(__file__).resolve().parents[2] / "results" / "paper.csv"
TABLE1_COLUMNS = (
    "adroit-hammer",
    "adroit-door",
    "adroit-pen",
    "easy",
    "medium",
    "hard",
    "very_hard",
    "average",
)
COLUMN_LABELS = {
    "adroit-hammer": "Adroit Hammer",
    "adroit-door": "Adroit Door",
    "adroit-pen": "Adroit Pen",
    "easy": "MW Easy (21)",
    "medium": "MW Medium (4)",
    "hard": "MW Hard (4)",
    "very_hard": "MW Very Hard (5)",
    "average": "Average (37)",
}
METHOD_LABELS = {
    "dp": "DP",
    "adaflow": "AdaFlow",
    "cp": "CP",
    "dp3": "DP3",
    "simple_dp3": "Simple DP3",
    "flowpolicy": "FlowPolicy",
    "mp1": "MP1",
}
# The dispersive ablation's rows, by the harness variant name.
DISPERSIVE_ROWS = {"on": "MP1", "off": "-Loss_dis"}
# The flow-ratio ablation's row labels as printed, by the paper's ratio.
FLOW_RATIO_ROWS = {0.0: "0 (r = t)", 0.25: "0.25", 0.5: "0.50", 0.75: "0.75", 1.0: "1.0"}


@lru_cache(maxsize=4)
def load_paper(path: str | None = None) -> pd.DataFrame:
    """Return results/paper.csv (table, method, column, mean, std, unit, note); raise UserError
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


def flow_ratio_label(paper_ratio: float) -> str | None:
    """Return the paper's row label for its flow ratio `paper_ratio`, or None."""
    for ratio, label in FLOW_RATIO_ROWS.items():
        if abs(ratio - paper_ratio) < 1e-9:
            return label
    return None
