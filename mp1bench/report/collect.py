"""Read an experiment's grid cells from the results store into one DataFrame (the report's only
reader): one row per (group, variant, method, task, seed), missing runs kept as "missing"."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench import registry
from mp1bench.config import RunSpec
from mp1bench.errors import UserError
from mp1bench.grid import Job, MissingCell, expand
from mp1bench.paper_data import ABSENT_SUITES
from mp1bench.records import RunRecords, Summary

COLUMNS = [
    "group",
    "variant",
    "method",
    "task",
    "suite",
    "difficulty",
    "in_table1",
    "seed",
    "run_id",
    "state",
    "detail",
    "overrides",
    "runtime",
    "profile",
    "epochs",
    "eval_episodes",
    "eval_epochs",
    "success_rates",
    "episodes",
    "success_steps",
    "top5",
    "final",
    "best",
    "infer_ms",
    "nfe",
    "n_params",
    "profile_deviations",
    "videos",  # the final evaluation's rollout videos (paths), when the run saved any
    "held_out",  # the final weights' success on held-out episodes (train.final_episodes)
    "held_out_n",  # how many held-out episodes
]


def _task_meta(task: str) -> dict[str, Any]:
    """Return suite, difficulty and in_table1 of a task (a Table-1 task of a suite that is not
    installed: from the paper's layout)."""
    for suite in registry.all_suites().values():
        if task in suite.task_names():
            info = suite.task_info(task)
            return {
                "suite": info.suite,
                "difficulty": info.difficulty,
                "in_table1": bool(info.in_table1),
            }
    for suite, entry in ABSENT_SUITES.items():
        if task in entry["tasks"]:
            return {"suite": suite, "difficulty": entry["difficulty"], "in_table1": True}
    return {"suite": "unknown", "difficulty": "unknown", "in_table1": False}


def _empty(**row: Any) -> dict[str, Any]:
    base = dict.fromkeys(COLUMNS)
    base.update(state="missing", success_rates=[], episodes=[], eval_epochs=[], success_steps=[])
    base.update(row)
    return base


def _read_run(
    records: RunRecords, spec: RunSpec, runtime: dict[str, Any], variant: str
) -> dict[str, Any]:
    """Return the measured fields of one grid cell, or state "missing" with a reason (a
    finished run without every evaluation its config implies is missing: never scored as
    whole)."""
    summ = records.summary()
    if runtime:
        return _read_variant(records, summ, variant)
    if summ is None:
        if (error := records.error()) is not None:
            detail = "failed: " + error[:80]
        elif records.has_evaluations():
            detail = f"unfinished ({len(records.evaluations())} evaluations)"
        else:
            detail = "not run"
        return {"state": "missing", "detail": detail}
    state = records.state(spec)
    if state.get("missing"):
        lost = ", ".join(map(str, state["missing"]))
        return {"state": "missing", "detail": f"incomplete: no evaluation of epochs {lost}"}
    evals = records.evaluations()
    n_held = int(spec.train.get("final_episodes", 0) or 0)
    held = records.variant(f"final{n_held}") if n_held else None
    return {
        "held_out": held.success_rate if held else None,
        "held_out_n": held.n if held else None,
        "state": "done",
        "detail": "",
        "profile": summ.profile,
        "epochs": summ.epochs,
        "eval_episodes": summ.eval_episodes,
        "eval_epochs": [e.epoch for e in evals],
        "success_rates": [e.success_rate for e in evals],
        "episodes": [list(e.success) for e in evals],
        "success_steps": list(evals[-1].success_step),
        "top5": summ.top5_mean,  # scored once, by the run (train/summary.py)
        "final": summ.final,
        "best": summ.best,
        "infer_ms": summ.infer_ms_median,
        "nfe": summ.nfe,
        "n_params": summ.n_params,
        "profile_deviations": list(summ.profile_deviations),
        "videos": [str(records.path / v) for v in evals[-1].videos],
    }


def _read_variant(records: RunRecords, summ: Summary | None, variant: str) -> dict[str, Any]:
    """Return the measured fields of an inference-only re-evaluation `variant` of a run (its
    one evaluation is its score), or state "missing" with a reason."""
    rec = records.variant(variant)
    if rec is None:
        reason = "not re-evaluated" if summ is not None else "base run not finished"
        return {"state": "missing", "detail": reason}
    return {
        "state": "done",
        "detail": f"re-evaluation {variant} at the final epoch",
        "profile": summ.profile if summ else None,
        "epochs": summ.epochs if summ else None,
        "eval_episodes": rec.n,
        "eval_epochs": [rec.epoch],
        "success_rates": [rec.success_rate],
        "episodes": [list(rec.success)],
        "success_steps": list(rec.success_step),
        "top5": rec.success_rate,
        "final": rec.success_rate,
        "best": rec.success_rate,
        "infer_ms": rec.infer_ms_median,
        "nfe": rec.nfe,
        "n_params": summ.n_params if summ else None,
        "profile_deviations": list(summ.profile_deviations) if summ else [],
    }


def collect(
    experiment: str,
    results_root: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> pd.DataFrame:
    """Return one row per grid cell of `experiment` at `profile` (default: the experiment's)
    (columns `COLUMNS`); cells whose run is absent, unfinished, failed, whose record is corrupt
    or whose task is not installed have state "missing" and say why. Raises UserError for an
    unknown experiment."""
    expansion = expand(experiment, seeds=seeds, profile=profile)
    rows = [_job_row(job, results_root) for job in expansion.jobs]
    rows += [_missing_row(cell) for cell in expansion.missing]
    return pd.DataFrame(rows, columns=COLUMNS)


def _job_row(job: Job, results_root: str | Path | None) -> dict:
    """Return the cell of one job of the grid, with what its run's records measured."""
    runtime = dict(job.runtime_values)
    row = _empty(
        group=job.group,
        variant=job.variant,
        method=job.spec.method,
        task=job.spec.task,
        seed=job.spec.seed,
        run_id=job.spec.run_id,
        runtime=runtime,
        overrides=dict(job.overrides),
        profile=job.spec.profile,
        epochs=job.spec.train.get("epochs"),
        eval_episodes=job.spec.train.get("eval_episodes"),
        **_task_meta(job.spec.task),
    )
    try:
        records = RunRecords.of(job.spec.run_id, results_root)
        measured = _read_run(records, job.spec, runtime, job.variant)
    except (UserError, KeyError, TypeError, ValueError) as exc:  # a corrupt record: its cell
        measured = {"state": "missing", "detail": f"failed: corrupt record ({exc})"[:160]}
    row.update({k: v for k, v in measured.items() if v is not None})
    return row


def _missing_row(cell: MissingCell) -> dict:
    """Return the missing cell of a grid cell whose suite is not installed."""
    return _empty(
        group=cell.group,
        variant=cell.variant,
        method=cell.method,
        task=cell.task,
        seed=cell.seed,
        detail="task not installed",
        overrides=dict(cell.overrides),
        runtime=dict(cell.runtime_values),
        profile=cell.profile,
        **_task_meta(cell.task),
    )
