"""The committed Table-1 report (results/table1_cpu/) is what the report code makes from the
committed run records (results/records/) and latency run (results/latency/)."""

import shutil
import subprocess
from pathlib import Path

import pytest

from mp1bench.report import build_report

ROOT = Path(__file__).resolve().parents[3]
COMMITTED = ROOT / "results" / "table1_cpu"


def committed_summaries() -> list[Path]:
    """Return the summary.json of every committed record (git's index; every record on disk
    outside a git checkout): runs a campaign finished since the last commit do not count."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "results/records/*/summary.json"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return sorted((ROOT / "results" / "records").glob("*/summary.json"))
    return [ROOT / line for line in out.splitlines() if line.strip()]


@pytest.mark.skipif(not COMMITTED.exists(), reason="no committed table1_cpu report")
def test_committed_tables_are_rebuilt_from_the_committed_records(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "results" / "latency", results / "latency")
    for summary in committed_summaries():
        shutil.copytree(summary.parent, results / "records" / summary.parent.name)
    out = tmp_path / "report"
    build_report("table1", results, out, profile="cpu", seeds=[0])
    committed = sorted((COMMITTED / "tables").glob("*.[mc][ds]*"))
    assert committed, "the committed report has no tables"
    for path in committed:
        rebuilt = out / "tables" / path.name
        assert rebuilt.read_text() == path.read_text(), path.name
