"""The committed reports (results/table1_cpu/, scaling_cpu/, ablations_cpu/) are what the
report code makes from the committed run records (results/records/) and latency run
(results/latency/)."""

import shutil
import subprocess
from pathlib import Path

import pytest

from mp1bench.report import build_report

ROOT = Path(__file__).resolve().parents[3]


def committed_records() -> list[Path]:
    """Return every committed file under results/records (git's index; every file on disk
    outside a git checkout): what a fresh clone has, not what a running campaign added."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "results/records"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return sorted(p for p in (ROOT / "results" / "records").rglob("*") if p.is_file())
    return [ROOT / line for line in out.splitlines() if line.strip()]


REPORTS = [  # (experiment, committed folder, build arguments)
    ("table1", "table1_cpu", {"profile": "cpu", "seeds": [0]}),
    ("scaling", "scaling_cpu", {"profile": "cpu"}),
    ("ablations", "ablations_cpu", {"profile": "cpu", "seeds": [0]}),
]


@pytest.mark.parametrize(("experiment", "folder", "kwargs"), REPORTS, ids=[r[0] for r in REPORTS])
def test_committed_tables_are_rebuilt_from_the_committed_records(
    tmp_path, experiment, folder, kwargs
):
    committed_dir = ROOT / "results" / folder
    if not committed_dir.exists():
        pytest.skip(f"no committed {folder} report")
    results = tmp_path / "results"
    shutil.copytree(ROOT / "results" / "latency", results / "latency")
    for path in committed_records():
        dst = results / path.relative_to(ROOT / "results")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dst)
    out = tmp_path / "report"
    build_report(experiment, results, out, **kwargs)
    committed = sorted((committed_dir / "tables").glob("*.[mc][ds]*"))
    assert committed, "the committed report has no tables"
    for path in committed:
        rebuilt = out / "tables" / path.name
        assert rebuilt.read_text() == path.read_text(), path.name
