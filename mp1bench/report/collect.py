"""Read an experiment's grid cells from the results store into one DataFrame (the report's only
reader): one row per (group, variant, method, task, seed), missing runs kept as "missing"."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from mp1bench.errors import UserError
from mp1bench.report import protocols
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
    from mp1bench import registry
    from mp1bench.report.paper import ABSENT_SUITES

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


def _parse_kv(items: tuple[str, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        try:
            out[key] = float(value) if "." in value else int(value)
        except ValueError:
            out[key] = value
    return out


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
            "success_steps": list(rec.get("success_step", [])),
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
        "success_steps": list(evals[-1].get("success_step", [])) if evals else [],
        "top5": protocols.paper_top5(rates),
        "final": protocols.final(rates),
        "best": protocols.best(rates),
        "infer_ms": summ.get("infer_ms_median"),
        "nfe": summ.get("nfe"),
        "n_params": summ.get("n_params"),
        "profile_deviations": summ.get("profile_deviations", []),
        "videos": [str(run.path / v) for v in evals[-1].get("videos", [])] if evals else [],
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
    from mp1bench.runner import _task_list, expand, load_experiment

    exp = load_experiment(experiment)
    expansion = expand(experiment, seeds=seeds, profile=profile)
    groups = {g.get("name", "main"): g for g in exp.get("grid", [])}
    rows = [_job_row(job, groups, results_root) for job in expansion.jobs]
    missing = set(expansion.missing_tasks)
    for gname, group in groups.items():
        tasks = [t.split(":")[-1] for t in _task_list(group["tasks"])]
        for task in (t for t in tasks if t in missing):
            rows += _uninstalled_rows(gname, group, task, seeds, expansion.profile)
    return pd.DataFrame(rows, columns=COLUMNS)


def _job_row(job: Any, groups: dict[str, Any], results_root: str | Path | None) -> dict:
    """Return the cell of one job of the grid, with what its run's records measured."""
    variants = groups[job.group].get("variants", [{"name": "default"}])
    spec_v = next((v for v in variants if v.get("name", "default") == job.variant), {})
    runtime = _parse_kv(job.runtime)
    row = _empty(
        group=job.group,
        variant=job.variant,
        method=job.spec.method,
        task=job.spec.task,
        seed=job.spec.seed,
        run_id=job.spec.run_id,
        runtime=runtime,
        overrides=dict(spec_v.get("overrides", {})),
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


def _uninstalled_rows(
    gname: str, group: dict[str, Any], task: str, seeds: list[int] | None, profile: str
) -> list[dict]:
    """Return the missing cells of a group's task whose suite is not installed."""
    rows = []
    for variant in group.get("variants", [{"name": "default"}]):
        for method in group["methods"]:
            for seed in (s for s in group["seeds"] if not seeds or s in seeds):
                rows.append(
                    _empty(
                        group=gname,
                        variant=variant.get("name", "default"),
                        method=method,
                        task=task,
                        seed=seed,
                        detail="task not installed",
                        overrides=dict(variant.get("overrides", {})),
                        runtime=dict(variant.get("runtime", {})),
                        profile=group.get("profile", profile),
                        **_task_meta(task),
                    )
                )
    return rows
