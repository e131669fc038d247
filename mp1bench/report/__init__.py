"""Turn stored runs into the paper's tables and figures: `build_report(experiment)`.

`build_report` is `report.build.build_report`, imported on first use: `mp1bench.report` stays
light for the trainer (which reads `protocols`), while `build` pulls in matplotlib and the
whole report."""

from __future__ import annotations

from typing import Any

__all__ = ["build_report"]


def __getattr__(name: str) -> Any:
    if name == "build_report":
        from mp1bench.report.build import build_report

        return build_report
    raise AttributeError(f"module 'mp1bench.report' has no attribute {name!r}")
