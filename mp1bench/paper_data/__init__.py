"""Packaged data: the paper's numbers (paper.csv, transcribed from its LaTeX tables), its
tables' layout (layout.toml) and what it claims of its ablations (claims.toml). The grid reads
the Table-1 tasks of suites that are not installed from here; the report reads the rest."""

from __future__ import annotations

import tomllib
from pathlib import Path

DATA = Path(__file__).resolve().parent
PAPER_CSV = DATA / "paper.csv"
LAYOUT = tomllib.loads((DATA / "layout.toml").read_text())
CLAIMS: dict[str, dict] = tomllib.loads((DATA / "claims.toml").read_text())
ABSENT_SUITES: dict[str, dict] = dict(LAYOUT["table1"].get("absent_suites", {}))
