"""The state of each job of an experiment, read from the results store alone."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mp1bench.errors import UserError
from mp1bench.runner import Job
from mp1bench.runner.lock import is_locked
from mp1bench.store import RunDir, read_json, read_jsonl


def job_state(job: Job, results: str | Path | None) -> dict[str, Any]:
    """Return {"state": done|running|failed|partial|pending, ...} of one job; a corrupt record
    makes its own job failed, with the reason."""
    try:
        return _job_state(job, results)
    except UserError as exc:
        return {**_row(job), "state": "failed", "error": str(exc)}


def _row(job: Job) -> dict[str, Any]:
    return {
        "group": job.group,
        "variant": job.variant,
        "method": job.spec.method,
        "task": job.spec.task,
        "seed": job.spec.seed,
        "run_id": job.spec.run_id,
    }


def _job_state(job: Job, results: str | Path | None) -> dict[str, Any]:
    run = RunDir.of(job.spec.run_id, results)
    row = _row(job)
    if job.runtime:
        recs = read_jsonl(run.extra_evals / f"{job.variant}.jsonl")
        if recs:
            return {**row, "state": "done", "success": recs[0]["success_rate"]}
        if run.variant_error(job.variant).exists():
            err = read_json(run.variant_error(job.variant)).get("error", "")
            return {**row, "state": "failed", "error": err}
    elif run.done:
        return {**row, "state": "done", "success": read_json(run.summary)["top5_mean"]}
    if is_locked(run.weights):
        return {**row, "state": "running"}
    if run.error.exists() and not job.runtime:
        return {**row, "state": "failed", "error": read_json(run.error).get("error", "")}
    if not job.runtime and (run.ckpt.exists() or run.evals.exists()):
        return {**row, "state": "partial", "evals": len(run.read_evals())}
    return {**row, "state": "pending"}


def pending(jobs: list[Job], results: str | Path | None) -> list[Job]:
    """Return the jobs that are neither done nor running now, each run once even when several
    grid cells name it (e.g. an ablation's default variant and a Table 1 run)."""
    out, seen = [], set()
    for job in jobs:
        key = (job.spec.run_id, job.runtime)
        if key not in seen and job_state(job, results)["state"] not in ("done", "running"):
            seen.add(key)
            out.append(job)
    return out
