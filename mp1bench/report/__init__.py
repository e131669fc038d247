"""Turn stored runs into the paper's tables and figures: `build_report(experiment)`."""

from __future__ import annotations

from pathlib import Path


def build_report(
    experiment: str,
    results_root: str | Path | None = None,
    out: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> Path:
    """Write the report of `experiment` at `profile` (default: the experiment's) and return
    the path of its REPORT.md (see build.py)."""
    # imported here: `mp1bench.report` stays light for the trainer (protocols), while build
    # pulls in matplotlib and the whole report
    from mp1bench.report.build import build_report as _build

    return _build(experiment, results_root=results_root, out=out, profile=profile, seeds=seeds)


__all__ = ["build_report"]
