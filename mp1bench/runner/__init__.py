"""Experiment grids as data: an experiment file expands to frozen run specs (BenchMARL's
"benchmark as an object"); executors only ever receive specs."""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mp1bench.config import RunSpec

log = logging.getLogger(__name__)
EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


@dataclass(frozen=True)
class Job:
    """One run of an experiment: the spec, and the grid cell it came from."""

    spec: RunSpec
    group: str
    variant: str
    runtime: tuple[str, ...] = ()  # inference-only settings (re-evaluations)


@dataclass
class Expansion:
    """The jobs of an experiment, and the grid cells that could not be expanded."""

    name: str
    profile: str
    jobs: list[Job] = field(default_factory=list)
    missing_tasks: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def experiment_names() -> list[str]:
    """Return the names of the built-in experiments."""
    return sorted(p.stem for p in EXPERIMENTS.glob("*.toml"))


def load_experiment(name: str) -> dict[str, Any]:
    """Return the parsed experiment file `name` (built-in name or a path to a TOML file)."""
    from mp1bench.config import load_named_toml

    path, data = load_named_toml("experiment", name, EXPERIMENTS)
    data.setdefault("name", path.stem)
    return data


def _task_list(items: list[str]) -> list[str]:
    """Expand "@table1" / "@<suite>" macros into task names (installed suites only)."""
    from mp1bench import registry

    out: list[str] = []
    for item in items:
        if item.startswith("@"):
            wanted = item[1:]
            for suite in registry.all_suites().values():
                for task in suite.task_names():
                    info = suite.task_info(task)
                    if wanted == "table1" and info.in_table1 or wanted == suite.name:
                        out.append(task)
            if wanted == "table1" and "adroit" not in registry.TASK_SUITES.names():
                out.extend(f"!adroit:adroit-{t}" for t in ("hammer", "door", "pen"))
        else:
            out.append(item)
    return out


def expand(
    name: str,
    tasks: list[str] | None = None,
    methods: list[str] | None = None,
    seeds: list[int] | None = None,
    profile: str | None = None,
) -> Expansion:
    """Return the jobs of experiment `name`, filtered by tasks, methods and seeds.

    Tasks that no installed suite provides are listed in `missing_tasks`, not run. Raises
    UserError for an unknown experiment, method, profile, key or value.
    """
    from mp1bench import registry
    from mp1bench.profiles import resolve

    exp = load_experiment(name)
    prof = profile or exp.get("profile", "smoke")
    out = Expansion(name=exp["name"], profile=prof, notes=list(exp.get("notes", [])))
    registry.refresh()  # an experiment may name a suite installed since the last lookup
    known_tasks = {t for s in registry.all_suites().values() for t in s.task_names()}
    for group in exp.get("grid", []):
        gname = group.get("name", "main")
        variants = group.get("variants", [{"name": "default"}])
        for method, task, seed, variant in itertools.product(
            group["methods"], _task_list(group["tasks"]), group["seeds"], variants
        ):
            if methods and method not in methods or seeds and seed not in seeds:
                continue
            task_name = task.split(":")[-1]
            if tasks and task_name not in tasks:
                continue
            if task.startswith("!") or task_name not in known_tasks:
                if task_name not in out.missing_tasks:
                    out.missing_tasks.append(task_name)
                continue
            overrides = [f"{k}={_fmt(v)}" for k, v in variant.get("overrides", {}).items()]
            overrides += [f"{k}={_fmt(v)}" for k, v in group.get("overrides", {}).items()]
            spec, *_ = resolve(method, task_name, seed, group.get("profile", prof), overrides)
            runtime = tuple(f"{k}={_fmt(v)}" for k, v in variant.get("runtime", {}).items())
            out.jobs.append(Job(spec, gname, variant.get("name", "default"), runtime))
    return out


def runtime_variants(spec: RunSpec) -> dict[str, tuple[str, ...]]:
    """Return {variant: runtime settings} of every inference-only variant (NFE, DDIM steps) of
    every built-in experiment whose grid holds `spec` at the spec's profile: the variants a run
    evaluates right after training, while its weights are in memory. Raises UserError if two
    experiments give one variant name different settings."""
    from mp1bench.errors import UserError

    out: dict[str, tuple[str, ...]] = {}
    for name in experiment_names():
        exp = expand(name, [spec.task], [spec.method], [spec.seed], profile=spec.profile)
        for job in exp.jobs:
            if not job.runtime or job.spec.run_id != spec.run_id:
                continue
            if out.setdefault(job.variant, job.runtime) != job.runtime:
                raise UserError(
                    f"variant {job.variant!r} has settings {out[job.variant]} and {job.runtime}"
                )
    return out


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_fmt(v) for v in value) + "]"
    return str(value)
