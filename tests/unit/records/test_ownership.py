"""The records layer owns every file of a run's folders: no module outside mp1bench/records/
(the package, the built-in policies and suites) builds a path to a run file, reaches the
folders' layout (`RunDir`) or a RunRecords' `dir`; it goes through RunRecords instead (prose,
a message or help text, may name a file)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
RUN_FILES = (
    "spec.json", "evals.jsonl", "train_log.jsonl", "summary.json", "error.json",
    "where.jsonl", "ckpt.pt", "final.pt", ".error.json",
)  # fmt: skip


def trespasses(source: str) -> list[str]:
    """Return what `source` does with a run's files that only the records layer may do."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = node.value.strip()  # a path: the name itself, or after a folder's slash
            found += [
                f"names {n!r}" for n in RUN_FILES if text in (n, f"/{n}") or text.endswith(f"/{n}")
            ]
        elif isinstance(node, ast.ImportFrom) and any(a.name == "RunDir" for a in node.names):
            found.append("imports RunDir")
        elif isinstance(node, ast.Attribute) and node.attr == "dir":
            found.append("reaches a RunRecords' dir")
    return found


def modules() -> list[Path]:
    packages = [ROOT / "mp1bench", ROOT / "baselines", ROOT / "tasks"]
    records = ROOT / "mp1bench" / "records"
    return sorted(p for d in packages for p in d.rglob("*.py") if records not in p.parents)


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_outside_records_opens_a_run_file(path):
    assert not trespasses(path.read_text()), path


def test_the_check_sees_each_way_in():
    assert trespasses('p = run / "summary.json"') == ["names 'summary.json'"]
    assert trespasses("from mp1bench.records.layout import RunDir") == ["imports RunDir"]
    assert trespasses("records.dir.error.exists()") == ["reaches a RunRecords' dir"]
    assert trespasses('f"{run}/final.pt"') == ["names 'final.pt'"]
    assert trespasses('"""Reads summary.json."""\nhelp = "give a final.pt"') == []  # prose
