"""Experiment grids as data: an experiment file (read and checked by `grid.experiments`)
expands to frozen run specs (BenchMARL's "benchmark as an object"), the jobs that the runner
executes and the report reads."""

from __future__ import annotations

import functools
import itertools
import logging
from dataclasses import dataclass, field
from typing import Any

from mp1bench import registry
from mp1bench.config import (
    RunSpec,
    TrainConfig,
    apply_overrides,
    did_you_mean,
)
from mp1bench.errors import UserError
from mp1bench.grid.experiments import EXPERIMENTS as EXPERIMENTS  # re-exported
from mp1bench.grid.experiments import REPORTS as REPORTS
from mp1bench.grid.experiments import check_experiment as check_experiment
from mp1bench.grid.experiments import experiment_names as experiment_names
from mp1bench.grid.experiments import load_experiment, task_list
from mp1bench.profiles import resolve, runtime_items, split_inference_only, split_overrides

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Job:
    """One run of an experiment: the spec, and the grid cell it came from. `runtime` holds
    the variant's inference-only settings as the `key=value` items a Trainer takes (empty: a
    training run; else a re-evaluation); `overrides` and `runtime_values` the variant's
    settings as typed values, as the experiment file gives them."""

    spec: RunSpec
    group: str
    variant: str
    runtime: tuple[str, ...] = ()
    overrides: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    runtime_values: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    # the profile's runtime train settings (eval_workers, ckpt_every_min, ...), resolved with
    # the spec: where and how fast the run goes, never part of its id (`runtime_items`)
    settings: tuple[str, ...] = field(default=(), hash=False, compare=False)


@dataclass(frozen=True)
class MissingCell:
    """A grid cell whose task no installed suite provides: reported as missing, never run."""

    group: str
    variant: str
    method: str
    task: str
    seed: int
    profile: str
    overrides: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    runtime_values: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)


@dataclass
class Expansion:
    """The jobs of an experiment, and the grid cells that could not be expanded (`missing`,
    one per cell, and `missing_tasks`, their tasks)."""

    name: str
    profile: str
    jobs: list[Job] = field(default_factory=list)
    missing_tasks: list[str] = field(default_factory=list)
    missing: list[MissingCell] = field(default_factory=list)


def expand(
    name: str,
    tasks: list[str] | None = None,
    methods: list[str] | None = None,
    seeds: list[int] | None = None,
    profile: str | None = None,
    groups: list[str] | None = None,
) -> Expansion:
    """Return the jobs of experiment `name`, filtered by tasks, methods, seeds and groups.

    Tasks that no installed suite provides are listed in `missing_tasks`, not run. Raises
    UserError for an unknown experiment, method, profile, key or value.
    """
    exp = load_experiment(name)
    prof = profile or exp.get("profile", "smoke")
    out = Expansion(name=exp["name"], profile=prof)
    registry.refresh()  # an experiment may name a suite installed since the last lookup
    known_tasks = {t for s in registry.all_suites().values() for t in s.task_names()}
    names = [g.get("name", "main") for g in exp.get("grid", [])]
    for g in groups or []:
        if g not in names:
            raise UserError(did_you_mean(f"group of experiment {out.name}", g, names))
    for group in exp.get("grid", []):
        gname = group.get("name", "main")
        if groups and gname not in groups:
            continue
        variants = group.get("variants", [{"name": "default"}])
        for method, task, seed, variant in itertools.product(
            group["methods"], task_list(group["tasks"]), group["seeds"], variants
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
            overrides = {**variant.get("overrides", {}), **group.get("overrides", {})}
            spec, _, train, _ = resolve(
                method, task_name, seed, group.get("profile", prof), overrides
            )
            values = dict(variant.get("runtime", {}))
            runtime = tuple(f"{k}={_fmt(v)}" for k, v in values.items())
            if runtime:
                _check_runtime(method, runtime, f"experiment {out.name} grid {gname!r}")
            vname, v_over = variant.get("name", "default"), dict(variant.get("overrides", {}))
            job = Job(spec, gname, vname, runtime, v_over, values, runtime_items(train))
            out.jobs.append(job)
    out.missing = _missing_cells(exp, out, methods, seeds, tasks, groups)
    return out


def _missing_cells(
    exp: dict[str, Any],
    out: Expansion,
    methods: list[str] | None,
    seeds: list[int] | None,
    tasks: list[str] | None,
    groups: list[str] | None = None,
) -> list[MissingCell]:
    """Return the cells of `out.missing_tasks`, group by group, task by task (filtered alike)."""
    cells = []
    for group in exp.get("grid", []):
        if groups and group.get("name", "main") not in groups:
            continue
        names = [t.split(":")[-1] for t in task_list(group["tasks"])]
        for task in (t for t in names if t in out.missing_tasks and (not tasks or t in tasks)):
            for variant in group.get("variants", [{"name": "default"}]):
                for method in (m for m in group["methods"] if not methods or m in methods):
                    for seed in (s for s in group["seeds"] if not seeds or s in seeds):
                        cells.append(
                            MissingCell(
                                group.get("name", "main"),
                                variant.get("name", "default"),
                                method,
                                task,
                                seed,
                                group.get("profile", out.profile),
                                dict(variant.get("overrides", {})),
                                dict(variant.get("runtime", {})),
                            )
                        )
    return cells


@functools.lru_cache(maxsize=1024)
def _check_runtime(method: str, runtime: tuple[str, ...], where: str) -> None:
    """Raise UserError unless every runtime setting of a variant is an inference-only setting
    of `method` or of training with a valid value (what `--dry-run` checks before any run)."""
    cls = registry.get_policy_class(method)
    changes_training, _ = split_inference_only(list(runtime), cls)
    if changes_training:
        raise UserError(
            f"{where}: runtime setting {changes_training[0]!r} changes training; "
            "put it under overrides"
        )
    train_items, policy_items = split_overrides(list(runtime), cls)
    apply_overrides(TrainConfig(), train_items, what=f"{where} runtime")
    apply_overrides(cls.config_class(), policy_items, what=f"{where} runtime")


def runtime_variants(spec: RunSpec) -> dict[str, tuple[str, ...]]:
    """Return {variant: runtime settings} of every inference-only variant (NFE, DDIM steps) of
    every built-in experiment whose grid holds `spec` at the spec's profile: the variants a run
    evaluates right after training, while its weights are in memory. Raises UserError if two
    experiments give one variant name different settings."""
    found = _variant_cells(spec.profile, [spec.task], [spec.method], [spec.seed])
    return found.get(spec.run_id, {})


def in_run_variants(profile: str) -> dict[str, dict[str, tuple[str, ...]]]:
    """Return {run_id: runtime_variants(spec)} of every run at `profile` that has any (one
    expansion per built-in experiment, not one per run). Raises UserError as runtime_variants."""
    return _variant_cells(profile)


def _variant_cells(
    profile: str,
    tasks: list[str] | None = None,
    methods: list[str] | None = None,
    seeds: list[int] | None = None,
) -> dict[str, dict[str, tuple[str, ...]]]:
    """Return {run_id: {variant: runtime}} of the inference-only cells of every built-in
    experiment at `profile` (filtered as `expand`); UserError for a variant name given two
    settings for one run."""
    out: dict[str, dict[str, tuple[str, ...]]] = {}
    for name in experiment_names():
        grids = load_experiment(name).get("grid", [])
        if not any(v.get("runtime") for g in grids for v in g.get("variants", [])):
            continue  # no inference-only cell: nothing to expand
        for job in expand(name, tasks, methods, seeds, profile=profile).jobs:
            if not job.runtime:
                continue
            mine = out.setdefault(job.spec.run_id, {})
            if mine.setdefault(job.variant, job.runtime) != job.runtime:
                raise UserError(
                    f"variant {job.variant!r} has settings {mine[job.variant]} and {job.runtime}"
                )
    return out


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_fmt(v) for v in value) + "]"
    return str(value)
