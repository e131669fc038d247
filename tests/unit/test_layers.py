"""The packages' layers, read from their imports against the table in docs/ARCHITECTURE.md:
every package of mp1bench/ has a row, imports only what its row allows, and a row allows only
packages of lower layers (so no arrow runs up and no circle can form)."""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "mp1bench"
ROW = re.compile(r"^\| (\d+) \| `([\w_]+)` \| (.+?) \|$", re.M)


def table() -> dict[str, tuple[int, set[str] | None]]:
    """Return {package: (layer, allowed imports, None for 'every lower layer')}."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    rows = {}
    for layer, name, allowed in ROW.findall(text):
        every = allowed.strip() == "every lower layer"
        names = set() if allowed.strip() == "-" else {a.strip() for a in allowed.split(",")}
        rows[name] = (int(layer), None if every else names)
    return rows


def packages(root: Path = PACKAGE) -> set[str]:
    """Return the top-level packages and modules of `root` that hold Python code."""
    return {p.relative_to(root).parts[0].removesuffix(".py") for p in root.rglob("*.py")}


@functools.cache
def imports(root: Path = PACKAGE) -> dict[str, set[tuple[str, str]]]:
    """Return {package: {(imported package, importing file)}} over every import, lazy ones too."""
    known, out = packages(root), {}
    for path in root.rglob("*.py"):
        here = path.relative_to(root).parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] == "mp1bench" and len(parts) > 1 and parts[1] in known - {here}:
                    out.setdefault(here, set()).add((parts[1], str(path.relative_to(root))))
    return out


def violations(package: str, root: Path = PACKAGE) -> list[tuple[str, str]]:
    """Return the (imported package, file) of `package`'s imports that its row does not allow."""
    rows = table()
    layer, allowed = rows[package]
    if allowed is None:  # every lower layer
        allowed = {p for p, (other, _) in rows.items() if other < layer}
    return sorted(
        (to, where) for to, where in imports(root).get(package, set()) if to not in allowed
    )


def test_every_package_has_a_row():
    assert packages() - set(table()) == set(), "add the package to docs/ARCHITECTURE.md"
    assert set(table()) - packages() == set(), "the table names a package that is gone"


def test_a_row_allows_only_lower_layers():
    rows = table()
    bad = [
        (name, other)
        for name, (layer, allowed) in rows.items()
        for other in allowed or ()
        if other not in rows or rows[other][0] >= layer
    ]
    assert not bad, bad


@pytest.mark.parametrize("package", sorted(packages()))
def test_a_package_imports_only_what_its_row_allows(package):
    bad = violations(package)
    assert not bad, f"{package} imports {bad}: not in its row of docs/ARCHITECTURE.md"


def test_the_check_sees_an_upward_import_even_a_lazy_one(tmp_path):
    root = tmp_path / "mp1bench"
    (root / "runner").mkdir(parents=True)
    (root / "runner" / "__init__.py").write_text("")
    (root / "train").mkdir()
    (root / "train" / "x.py").write_text("def f():\n    from mp1bench.runner import y\n")
    assert violations("train", root) == [("runner", "train/x.py")]
