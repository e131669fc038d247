"""The ablations report's comparisons, as its experiment file declares them
([[analysis.comparisons]]: a group, which of its runs are X and Y, the paper's claim it
tests), made from the run cells in the declared order."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pandas as pd

from mp1bench.errors import UserError
from mp1bench.report import paper
from mp1bench.report.ablations.compare import Comparison, compare
from mp1bench.report.ablations.flow import flow_collapse
from mp1bench.report.table_defs import label

SHAPES = {  # what X and Y are in a group, per method (methods: across the group's methods)
    "pair": "the variants named x and y",
    "ends": "its lowest-numbered variant and its highest",
    "trend": "its highest-numbered variant and its lowest",
    "methods": "the reference method and each other, at each variant",
}
SPEC_KEYS = ("group", "shape", "x", "y", "title", "claim")


def declared(exp: dict[str, Any]) -> list[dict[str, Any]]:
    """Return the experiment's declared comparisons, each with its shape ("pair" where it
    names x and y); raise UserError for an unknown key, shape or claim, in one line."""
    specs = exp.get("analysis", {}).get("comparisons", [])
    out = []
    for spec in specs:
        where = f"experiment {exp['name']}: comparison {spec.get('group', '?')!r}"
        if unknown := sorted(set(spec) - set(SPEC_KEYS)):
            raise UserError(f"{where} has unknown key(s) {', '.join(unknown)}")
        shape = spec.get("shape", "pair")
        if shape not in SHAPES or (shape == "pair") != ("x" in spec and "y" in spec):
            raise UserError(f"{where}: shape {shape!r} is not one of {', '.join(SHAPES)} "
                            "(a pair names x and y; no other shape does)")  # fmt: skip
        if "claim" in spec:
            paper.claim(spec["claim"])
        out.append({**spec, "shape": shape})
    return out


def cells(df: pd.DataFrame, group: str, variant: str, method: str | None = None) -> pd.DataFrame:
    rows = df[(df.group == group) & (df.variant == variant)]
    return rows if method is None else rows[rows.method == method]


def ordered(df: pd.DataFrame, group: str) -> list[str]:
    """Return a sweep group's variants ordered by the number after their '='."""
    names = list(dict.fromkeys(df[df.group == group].variant))
    return sorted(names, key=lambda v: float(v.split("=")[-1]))


def methods_of(df: pd.DataFrame, group: str) -> list[str]:
    return list(dict.fromkeys(df[df.group == group].method))


def paper_mean_difference(group: str, x: str, y: str) -> float | None:
    """Return the paper's mean over the tasks of its table of `group` of our variant x's row
    minus y's (layout.toml's rows), or None where it prints no such rows."""
    rows = paper.ABLATION_ROWS.get(group, {})
    if x not in rows or y not in rows:
        return None
    table = paper.load_paper()
    table = table[(table.table == group) & (table.column != "average")]
    a = table[table.method == rows[x]].set_index("column")["mean"]
    b = table[table.method == rows[y]].set_index("column")["mean"]
    both = a.index.intersection(b.index)
    return float((a[both] - b[both]).mean()) if len(both) else None


def _pairs(df: pd.DataFrame, spec: dict, reference: str | None) -> Iterator[tuple]:
    """Yield (name, X's method, X's variant, Y's method, Y's variant) of one declared
    comparison, in the report's order."""
    group, shape, title = spec["group"], spec["shape"], spec.get("title", "")
    methods = methods_of(df, group)
    variants = [] if shape == "pair" else ordered(df, group)  # a pair's need no number
    if shape == "methods":
        for other in (m for m in methods if reference in methods and m != reference):
            for v in variants:
                yield f"{v}: {label(reference)} − {label(other)}", reference, v, other, v
        return
    if shape == "pair":
        x, y = spec["x"], spec["y"]
    elif len(variants) < 2:
        return
    else:
        x, y = (variants[0], variants[-1]) if shape == "ends" else (variants[-1], variants[0])
    for m in methods:
        name = f"{label(m)}: {x} − {y}"
        if title:  # a title names the comparison; the method only where the group has several
            name = f"{title}: {x} − {y}" if len(methods) < 2 else f"{label(m)}, {title}: {x} − {y}"
        yield name, m, x, m, y


def comparisons(
    df: pd.DataFrame, reference: str | None, specs: list[dict[str, Any]]
) -> list[Comparison]:
    """Return every declared comparison the experiment's groups allow, in the report's order."""
    out = []
    for spec in specs:
        group = spec["group"]
        said = paper.claim(spec["claim"]) if "claim" in spec else {}
        for name, mx, vx, my, vy in _pairs(df, spec, reference):
            diff = paper_mean_difference(group, vx, vy)
            fields = {
                "paper_diff": diff,
                "collapse": flow_collapse(),
                "x": label(mx),
                "y": label(my),
            }
            out.append(
                compare(
                    cells(df, group, vx, mx), cells(df, group, vy, my), spec["shape"], name,
                    claim=said.get("says", "").format(**fields), sign=int(said.get("sign", 0)),
                    paper_diff=diff if said else None, group=group, variants=(vx, vy),
                    readings=tuple(said.get("readings", ())),
                )
            )  # fmt: skip
    return out
