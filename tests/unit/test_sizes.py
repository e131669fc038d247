"""Small modules and short functions: no module of mp1bench/ over 300 lines and no function
over 60, unless docs/ARCHITECTURE.md names it under "Long modules and functions" with a
reason (and names only what is long)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "mp1bench"
MAX_MODULE, MAX_FUNCTION = 300, 60
NAMED = re.compile(r"^\| `(mp1bench/[\w/.]+\.py(?::[\w.]+)?)` \| \S.* \|$", re.M)


def named() -> set[str]:
    """Return the modules (`path`) and functions (`path:name`) the architecture notes name."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    section = text.split("### Long modules and functions", 1)[-1].split("\n## ", 1)[0]
    return set(NAMED.findall(section))


def long_ones() -> set[str]:
    """Return the modules and functions over the limits."""
    out = set()
    for path in PACKAGE.rglob("*.py"):
        rel = str(path.relative_to(ROOT))
        source = path.read_text()
        if len(source.splitlines()) > MAX_MODULE:
            out.add(rel)
        for node in ast.walk(ast.parse(source)):
            is_function = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            if is_function and node.end_lineno - node.lineno + 1 > MAX_FUNCTION:
                out.add(f"{rel}:{node.name}")
    return out


def test_no_long_module_or_function_goes_unnamed():
    assert long_ones() - named() == set(), "split it, or name it with a reason"


def test_only_what_is_long_is_named():
    assert named() - long_ones() == set(), "no longer long: take it out of the list"
