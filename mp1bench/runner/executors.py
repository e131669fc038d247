"""Executors for a sweep: `debug` (in this process, errors raised), `local` (one run after
another, or `--jobs N` processes) and `slurm` (job arrays through submitit, requeued from
checkpoints on timeout or pre-emption), each job through `runner.run.run_one`. A failing run
leaves its failure record and never stops a sweep."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing as mp
import os
import signal
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import submitit
from tqdm.auto import tqdm

from mp1bench.host import stop_signals
from mp1bench.runner import Job, gpus
from mp1bench.runner.run import run_one

log = logging.getLogger(__name__)


class RunJob(submitit.helpers.Checkpointable):
    """A callable that trains (or re-evaluates) one job; re-entrant, so a requeued or restarted
    job resumes from its run folder. Returns {"run_id", "status", "error"}."""

    def __init__(
        self,
        job: Job,
        results: str | Path | None,
        data: str | Path | None,
        threads: int = 0,
        raise_errors: bool = False,
        device: str = "auto",
    ) -> None:
        self.job = job
        self.results = str(results) if results is not None else None
        self.data = str(data) if data is not None else None
        self.threads = threads
        self.raise_errors = raise_errors
        self.device = device  # train.device: "cpu" lets a full-scale profile train on a CPU

    def __call__(self) -> dict[str, Any]:
        runtime = [f"num_threads={self.threads}"] if self.threads else []
        runtime += [f"device={self.device}"] if self.device != "auto" else []
        outcome = run_one(
            self.job, self.results, self.data, runtime, raise_errors=self.raise_errors
        )
        if outcome.status in ("failed", "refused"):
            log.warning("run %s failed: %s", outcome.run_id, outcome.error)
        return outcome.as_dict()


def _run_in_process(
    job: Job, results: Any, data: Any, threads: int, device: str = "auto"
) -> dict[str, Any]:
    return RunJob(job, results, data, threads, device=device)()


class SweepStopped(RuntimeError):
    """A signal stopped a local sweep: the runs in flight checkpointed, no new run started."""

    def __init__(self, signum: int, outcomes: list[dict[str, Any]], left: int) -> None:
        name = signal.Signals(signum).name
        super().__init__(f"{name}: {left} runs not finished; run the same command to resume")
        self.outcomes = outcomes


def _stop_requests() -> AbstractContextManager[dict[str, Any]]:
    """Record SIGTERM / SIGINT in the yielded dict for the duration of a sweep (a training run
    inside hands its signal on to this handler after checkpointing; one that came while a run
    was starting reaches that run's own handler when it opens: `host.stop_signals`)."""
    return stop_signals((signal.SIGTERM, signal.SIGINT), hand_on=False)


def run_local(
    jobs: list[Job],
    results: Any,
    data: Any,
    n_jobs: int = 1,
    progress: bool = True,
    device: str = "auto",
) -> list[dict[str, Any]]:
    """Run jobs one after another (n_jobs=1) or in n_jobs processes with their own threads,
    each pinned to one of the visible GPUs in turn (`runner.gpus.deal`).

    SIGTERM or SIGINT lets the runs in flight checkpoint, starts no new run and raises
    SweepStopped once they have stopped."""
    with _stop_requests() as stop:
        if n_jobs <= 1:
            out = []
            for job in tqdm(jobs, desc="sweep", disable=not progress):
                if stop:
                    break
                out.append(RunJob(job, results, data, device=device)())
        else:
            out = _run_pool(jobs, results, data, n_jobs, progress, stop, device)
    finished = sum(o.get("status") == "done" for o in out)
    if stop:
        raise SweepStopped(stop["signal"], out, len(jobs) - finished)
    return out


def _run_pool(
    jobs: list[Job],
    results: Any,
    data: Any,
    n_jobs: int,
    progress: bool,
    stop: dict[str, int],
    device: str = "auto",
) -> list[dict[str, Any]]:
    threads = max(1, (os.cpu_count() or 1) // n_jobs)
    ctx = mp.get_context("spawn")
    slots = ctx.Queue()
    for gpu in gpus.deal(n_jobs, gpus.visible_gpus()):
        slots.put(gpu)
    out: list[dict[str, Any]] = []
    pool_args = {"mp_context": ctx, "initializer": gpus.pin_worker, "initargs": (slots,)}
    with cf.ProcessPoolExecutor(n_jobs, **pool_args) as pool:
        futures = [pool.submit(_run_in_process, j, results, data, threads, device) for j in jobs]
        forwarded = False
        bar = tqdm(total=len(futures), desc="sweep", disable=not progress)
        pending = set(futures)
        while pending:
            done, pending = cf.wait(pending, timeout=0.5, return_when=cf.FIRST_COMPLETED)
            for f in done:
                if not f.cancelled():
                    out.append(f.result())
                bar.update(1)
            if stop and not forwarded:  # no new run; the running ones checkpoint and stop
                forwarded = True
                for f in pending:
                    f.cancel()
                for proc in list(getattr(pool, "_processes", {}).values()):
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(proc.pid, signal.SIGTERM)
        bar.close()
    return out


def run_debug(
    jobs: list[Job], results: Any, data: Any, device: str = "auto"
) -> list[dict[str, Any]]:
    """Run jobs in this process, raising the first error (for debugging a plugin)."""
    return [RunJob(j, results, data, raise_errors=True, device=device)() for j in jobs]
