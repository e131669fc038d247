"""The packages' layers, read from their imports: records under train, runner and report;
train and report never import each other or the runner; no circle between them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "mp1bench"
LAYERS = ("records", "grid", "train", "runner", "report")
FORBIDDEN = {
    "records": {"train", "runner", "report", "grid"},
    "grid": {"train", "runner", "report"},
    "train": {"runner", "report", "grid"},
    "report": {"train", "runner"},
}


def imports() -> dict[str, set[tuple[str, str]]]:
    """Return {layer: {(imported layer, importing file)}} over every import, lazy ones too."""
    out: dict[str, set[tuple[str, str]]] = {layer: set() for layer in LAYERS}
    for path in PACKAGE.rglob("*.py"):
        layer = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        if layer not in out:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                inside = parts[0] == "mp1bench" and len(parts) > 1 and parts[1] in out
                if inside and parts[1] != layer:
                    out[layer].add((parts[1], str(path.relative_to(PACKAGE))))
    return out


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_never_imports_those_above_it(layer):
    bad = sorted((to, where) for to, where in imports()[layer] if to in FORBIDDEN[layer])
    assert not bad, f"{layer} imports {bad}"


def test_no_circle_between_the_layers():
    graph = {layer: {to for to, _ in edges} for layer, edges in imports().items()}

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    circles = [layer for layer in LAYERS if layer in reach(layer)]
    assert not circles, {layer: graph[layer] for layer in circles}
