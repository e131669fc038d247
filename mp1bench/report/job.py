"""What a report builder is given: the experiment, where its records are, where to write."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class ReportJob:
    """One report to build: `exp` is the loaded experiment file and `experiment` the name or
    path it was loaded from; runs are read from `root` (filtered to `profile` and `seeds` when
    given) and the report is written into `out_dir` (a folder built aside by the caller)."""

    exp: dict[str, Any]
    experiment: str
    root: Path
    out_dir: Path
    profile: str | None = None
    seeds: list[int] | None = None
