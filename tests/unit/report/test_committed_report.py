"""The committed reports (results/table1_cpu/, scaling_cpu/, ablations_cpu/) are what the
report code makes from the committed run records (results/records/) and latency run
(results/latency/)."""

import shutil
import subprocess
from pathlib import Path

import pytest

from mp1bench.report import build_report

ROOT = Path(__file__).resolve().parents[3]


def copy_committed_records(results: Path) -> None:
    """Write every committed file under results/records into `results/records` as git's index
    holds it (outside a git checkout: as on disk): what a fresh clone has, neither what a
    running campaign added nor what it rewrote since."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "results/records"],
            cwd=ROOT, capture_output=True, check=True,
        ).stdout  # fmt: skip
        assert results.name == "results"  # checkout-index writes <prefix>results/records/...
        prefix = f"{results.parent}/"
        subprocess.run(
            ["git", "checkout-index", f"--prefix={prefix}", "--stdin", "-z"],
            cwd=ROOT, input=listed, capture_output=True, check=True,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(ROOT / "results" / "records", results / "records", dirs_exist_ok=True)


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
    copy_committed_records(results)
    out = tmp_path / "report"
    build_report(experiment, results, out, **kwargs)
    committed = sorted((committed_dir / "tables").glob("*.[mc][ds]*"))
    assert committed, "the committed report has no tables"
    for path in committed:
        rebuilt = out / "tables" / path.name
        assert rebuilt.read_text() == path.read_text(), path.name
