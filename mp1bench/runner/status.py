"""The state of each job of an experiment, read from the results store alone."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mp1bench.errors import UserError
from mp1bench.records import RunRecords
from mp1bench.runner import Job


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
    records = RunRecords.of(job.spec.run_id, results)
    row = _row(job)
    if not job.runtime:
        return {**row, **records.state(job.spec)}
    done = records.variant(job.variant)
    if done is not None:
        return {**row, "state": "done", "success": done.success_rate, "variant_of": job.variant}
    if (err := records.error(job.variant)) is not None:
        return {**row, "state": "failed", "error": err}
    if records.running():
        return {**row, "state": "running"}
    return {**row, "state": "pending"}


def describe(state: dict[str, Any]) -> str:
    """Return the words after a job's state in `status`: its score, how far its training and
    its evaluations have got, or its error."""
    parts = []
    if "success" in state:  # a variant is one re-evaluation of the final weights, not a top-5
        score = "re-evaluation" if state.get("variant_of") else "top-5"
        parts.append(f"{score} {state['success']:.2f}")
    if "expected" in state and state["state"] != "done":
        if "epoch" in state:
            parts.append(f"epoch {state['epoch']}/{state['epochs']}")
        parts.append(f"evaluations {state['evals']}/{state['expected']}")
        if "last_step" in state:
            parts.append(f"last at step {state['last_step'] or 0:,}: {state['last_success']:.2f}")
        if state.get("left_h") is not None:
            parts.append(f"about {_duration(state['left_h'])} left at this machine's pace")
    elif state.get("missing"):
        lost = ", ".join(map(str, state["missing"]))
        parts.append(f"INCOMPLETE: no evaluation of epochs {lost}; not scored, retrain it")
    if "error" in state:
        parts.append(str(state["error"]))
    return ", ".join(parts)


def _duration(hours: float) -> str:
    return f"{hours * 60:.0f} min" if hours < 1 else f"{hours:.1f} h"


def with_time_left(jobs: list[Job], rows: list[dict[str, Any]], results: str | Path | None) -> None:
    """Add "left_h" (runner.cost.time_left) to the rows of unfinished runs that have trained
    an epoch, calibrating on this machine's finished runs only if there is one."""
    from mp1bench.runner.cost import calibrate, time_left

    unfinished = [(j, r) for j, r in zip(jobs, rows) if "epoch" in r and r["state"] != "done"]
    if not unfinished:
        return
    cal = calibrate(results)
    for job, row in unfinished:
        row["left_h"] = time_left(job, row, cal)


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


def split_in_run(
    todo: list[Job],
    results: str | Path | None,
    built_in: list[Job] | None = None,
) -> tuple[list[Job], list[Job]]:
    """Return (to submit, evaluated in-run) of pending jobs `todo`: an inference-only variant
    that its run evaluates right after training (`runtime_variants`) is no job of its own
    while that run is to train here or is training now; the others are submitted.
    `built_in`: the jobs of the built-in experiment `todo` comes from (each of its variants is
    one of its runs' `runtime_variants`), which spares expanding every experiment again."""
    from mp1bench.grid import in_run_variants

    if built_in is not None:
        cells: dict[str, dict[str, tuple[str, ...]]] = {}
        for job in (j for j in built_in if j.runtime):
            cells.setdefault(job.spec.run_id, {})[job.variant] = job.runtime
    else:
        cells = {}
        for profile in {j.spec.profile for j in todo if j.runtime}:
            cells.update(in_run_variants(profile))
    training = {j.spec.run_id for j in todo if not j.runtime}
    submit, in_run = [], []
    for job in todo:
        run_id = job.spec.run_id
        evaluated = cells.get(run_id, {}).get(job.variant) == job.runtime
        by_run = run_id in training or RunRecords.of(run_id, results).running()
        (in_run if job.runtime and evaluated and by_run else submit).append(job)
    return submit, in_run
