"""Read an experiment's grid cells from the results store into one DataFrame (the report's only
reader): one row per (group, variant, method, task, seed), missing runs kept as "missing"."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench import registry
from mp1bench.errors import UserError
from mp1bench.report import protocols
from mp1bench.report.paper import ABSENT_SUITES
from mp1bench.runner import Job, MissingCell, expand
from mp1bench.store import RunDir, read_json, read_jsonl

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


def _read_run(run: RunDir, runtime: dict[str, Any], variant: str) -> dict[str, Any]:
    """Return the measured fields of one grid cell, or state "missing" with a reason."""
    if runtime:
        recs = read_jsonl(run.extra_evals / f"{variant}.jsonl")
        if not recs:
            reason = "not re-evaluated" if run.done else "base run not finished"
            return {"state": "missing", "detail": reason}
        rec = recs[0]
        summ = read_json(run.summary) if run.done else {}
        rate = float(rec["success_rate"])
        return {
            "state": "done",
            "detail": f"re-evaluation {variant} at the final epoch",
            "profile": summ.get("profile"),
            "epochs": summ.get("epochs"),
            "eval_episodes": len(rec.get("success", [])),
            "eval_epochs": [rec.get("epoch")],
            "success_rates": [rate],
            "episodes": [list(rec.get("success", []))],
            "success_steps": _success_steps(rec),
            "top5": rate,
            "final": rate,
            "best": rate,
            "infer_ms": rec.get("infer_ms_median"),
            "nfe": rec.get("nfe"),
            "n_params": summ.get("n_params"),
            "profile_deviations": summ.get("profile_deviations", []),
        }
    if not run.done:
        if run.error.exists():
            detail = "failed: " + str(read_json(run.error).get("error", ""))[:80]
        elif run.evals.exists():
            detail = f"unfinished ({len(run.read_evals())} evaluations)"
        else:
            detail = "not run"
        return {"state": "missing", "detail": detail}
    summ = read_json(run.summary)
    evals = run.read_evals()
    rates = [float(e["success_rate"]) for e in evals] or list(summ.get("success_rates", []))
    return {
        "state": "done",
        "detail": "",
        "profile": summ.get("profile"),
        "epochs": summ.get("epochs"),
        "eval_episodes": summ.get("eval_episodes"),
        "eval_epochs": [int(e["epoch"]) for e in evals] or list(summ.get("eval_epochs", [])),
        "success_rates": rates,
        "episodes": [list(e.get("success", [])) for e in evals],
        "success_steps": _success_steps(evals[-1]) if evals else [],
        "top5": protocols.paper_top5(rates),
        "final": protocols.final(rates),
        "best": protocols.best(rates),
        "infer_ms": summ.get("infer_ms_median"),
        "nfe": summ.get("nfe"),
        "n_params": summ.get("n_params"),
        "profile_deviations": summ.get("profile_deviations", []),
        "videos": [str(run.path / v) for v in evals[-1].get("videos", [])] if evals else [],
    }


def _success_steps(rec: dict[str, Any]) -> list[int | None]:
    """Return an evaluation's success steps, None for every episode that is not a success
    (records written before the rollout did so carry a step for a "final" task's episode
    that succeeded mid-way and ended failing)."""
    steps = list(rec.get("success_step", []))
    success = list(rec.get("success", [])) or [True] * len(steps)
    return [s if ok else None for s, ok in zip(steps, success)]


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
        measured = _read_run(RunDir.of(job.spec.run_id, results_root), runtime, job.variant)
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
