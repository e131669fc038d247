"""Experiment files: the built-in ones and any TOML path, read and checked (every key, every
grid group and variant) before anything expands, and their task lists ("@table1", "@suite")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mp1bench import registry
from mp1bench.config import check_keys, check_type, load_named_toml
from mp1bench.errors import UserError
from mp1bench.paper_data import ABSENT_SUITES
from mp1bench.records.run import check_name

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def experiment_names() -> list[str]:
    """Return the names of the built-in experiments."""
    return sorted(p.stem for p in EXPERIMENTS.glob("*.toml"))


def load_experiment(name: str) -> dict[str, Any]:
    """Return the parsed experiment file `name` (built-in name or a path to a TOML file)."""
    path, data = load_named_toml("experiment", name, EXPERIMENTS)
    data.setdefault("name", path.stem)
    check_experiment(data)
    return data


EXPERIMENT_KEYS = (
    "name", "profile", "notes", "description", "reference", "baseline", "report", "analysis",
    "grid",
)  # fmt: skip
REPORTS = ("standard", "scaling", "ablations")  # the report an experiment is built into
GRID_KEYS = ("name", "methods", "tasks", "seeds", "variants", "overrides", "profile")
VARIANT_KEYS = ("name", "overrides", "runtime")


def check_experiment(exp: dict[str, Any]) -> None:
    """Raise UserError for an experiment file with an unknown key, a missing or mistyped grid
    entry (methods, tasks and seeds are non-empty lists; seeds are integers >= 0) or
    variant."""
    name = exp["name"]
    check_type("experiment name", name, str, "a string")
    check_name("experiment", name)  # it names the report's folder
    check_keys(f"key in experiment {name}", exp, EXPERIMENT_KEYS)
    if exp.get("report", "standard") not in REPORTS:
        raise UserError(
            f"experiment {name}: report = {exp['report']!r} is not one of {', '.join(REPORTS)}"
        )
    check_type(f"experiment {name}: grid", exp.get("grid", []), list, "a list of [[grid]] tables")
    for i, group in enumerate(exp.get("grid", [])):
        where = f"experiment {name} grid {group.get('name', i)!r}"
        check_type(where, group, dict, "a table")
        check_keys(f"key in {where}", group, GRID_KEYS)
        for key, kind in (("methods", str), ("tasks", str), ("seeds", int)):
            if key not in group:
                raise UserError(f"{where} has no {key} list")
            values = group[key]
            check_type(f"{where}: {key}", values, list, f"a list of {kind.__name__}")
            if not values:  # `methods = []`: a group of no runs is a mistake, not 0 runs
                raise UserError(f"{where}: {key} = [] lists no {key}; name at least one")
            for v in values:
                check_type(f"{where}: {key} entry", v, kind, f"a {kind.__name__}")
            if key == "seeds" and any(not 0 <= v < 2**32 for v in values):
                raise UserError(f"{where}: seeds must lie in [0, 2**32 - 1], got {values}")
            if len(set(values)) != len(values):
                raise UserError(f"{where}: {key} lists {values}: an entry twice")
        check_type(f"{where}: overrides", group.get("overrides", {}), dict, "a table")
        check_type(f"{where}: variants", group.get("variants", []), list, "a list of tables")
        names = [v.get("name", "default") for v in group.get("variants", []) if isinstance(v, dict)]
        if len(set(names)) != len(names):
            raise UserError(f"{where}: two variants are named alike ({names})")
        check_name("grid", str(group.get("name", "main")))
        for variant in group.get("variants", []):
            check_type(f"{where}: variant", variant, dict, "a table")
            check_keys(f"key in a variant of {where}", variant, VARIANT_KEYS)
            check_name(f"a variant of {where}:", str(variant.get("name", "default")))
            for key in ("overrides", "runtime"):
                check_type(f"{where}: variant {key}", variant.get(key, {}), dict, "a table")


def task_list(items: list[str]) -> list[str]:
    """Expand "@table1" / "@<suite>" macros into task names (installed suites only)."""
    out: list[str] = []
    for item in items:
        if item.startswith("@"):
            wanted = item[1:]
            for suite in registry.all_suites().values():
                for task in suite.task_names():
                    info = suite.task_info(task)
                    if wanted == "table1" and info.in_table1 or wanted == suite.name:
                        out.append(task)
            if wanted == "table1":  # the paper's tasks of a suite not installed: missing cells
                out.extend(_absent_table1_tasks(registry.TASK_SUITES.names()))
        else:
            out.append(item)
    return out


def _absent_table1_tasks(installed: list[str]) -> list[str]:
    """Return "!<suite>:<task>" for the Table-1 tasks of every suite that is not installed
    (from the paper's layout, packaged data)."""
    return [
        f"!{suite}:{task}"
        for suite, entry in ABSENT_SUITES.items()
        if suite not in installed
        for task in entry["tasks"]
    ]
