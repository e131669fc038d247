"""Executors for a sweep: `debug` (in this process, errors raised), `local` (one run after
another, or `--jobs N` processes) and `slurm` (job arrays through submitit, requeued from
checkpoints on timeout or pre-emption). A failing run leaves error.json and never stops a sweep."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import math
import multiprocessing as mp
import os
import re
import signal
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import submitit
from tqdm.auto import tqdm

from mp1bench.config import did_you_mean
from mp1bench.errors import UserError
from mp1bench.runner import Job
from mp1bench.runner.lock import RunBusy, run_lock
from mp1bench.store import RunDir, write_json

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
    ) -> None:
        self.job = job
        self.results = str(results) if results is not None else None
        self.data = str(data) if data is not None else None
        self.threads = threads
        self.raise_errors = raise_errors

    def __call__(self) -> dict[str, Any]:
        from mp1bench.train import Preempted, Trainer

        spec = self.job.spec
        threads = [f"num_threads={self.threads}"] if self.threads else []
        run = RunDir.of(spec.run_id, self.results)
        out: dict[str, Any] = {"run_id": spec.run_id, "variant": self.job.variant}
        where = {"results": self.results, "data": self.data, "progress": False}
        try:
            with run_lock(run.weights):
                # an inference-only variant of a run not trained yet trains it first (which
                # evaluates the variant); the base run never trains under the variant's settings
                if not self.job.runtime or not run.done:
                    Trainer(spec, runtime=threads, **where)()
                if self.job.runtime:
                    Trainer(spec, runtime=[*self.job.runtime, *threads], **where).reevaluate(
                        self.job.variant
                    )
            out["status"] = "done"
        except RunBusy as exc:
            out.update(status="busy", error=str(exc))
        except Preempted as exc:  # checkpointed; a later sweep resumes it
            out.update(status="preempted", error=str(exc))
        except Exception as exc:
            if self.raise_errors:
                raise
            out.update(status="failed", error=f"{type(exc).__name__}: {exc}")
            log.warning("run %s failed: %s", spec.run_id, exc)
            record = {"error": out["error"], "traceback": traceback.format_exc()}
            path = run.variant_error(self.job.variant) if self.job.runtime else run.error
            if self.job.runtime or not run.error.exists():
                with contextlib.suppress(OSError):
                    write_json(path, record)
        return out


@dataclass
class SlurmOptions:
    """Slurm resources of each array task (None leaves the cluster's default)."""

    partition: str | None = None
    time_min: int = 600
    gpus: int = 0
    cpus: int = 1
    mem_gb: float | None = None
    array_parallelism: int = 64
    signal_delay_s: int = 90
    extra: dict[str, Any] = field(default_factory=dict)


def _run_in_process(job: Job, results: Any, data: Any, threads: int) -> dict[str, Any]:
    return RunJob(job, results, data, threads)()


class SweepStopped(RuntimeError):
    """A signal stopped a local sweep: the runs in flight checkpointed, no new run started."""

    def __init__(self, signum: int, outcomes: list[dict[str, Any]], left: int) -> None:
        name = signal.Signals(signum).name
        super().__init__(f"{name}: {left} runs not finished; run the same command to resume")
        self.outcomes = outcomes


@contextmanager
def _stop_requests() -> Iterator[dict[str, int]]:
    """Record SIGTERM / SIGINT in the yielded dict for the duration of a sweep (a training run
    inside hands its signal on to this handler after checkpointing)."""
    flag: dict[str, int] = {}
    sigs = (signal.SIGTERM, signal.SIGINT)
    old = {s: signal.signal(s, lambda n, _f: flag.setdefault("signal", n)) for s in sigs}
    try:
        yield flag
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def run_local(
    jobs: list[Job], results: Any, data: Any, n_jobs: int = 1, progress: bool = True
) -> list[dict[str, Any]]:
    """Run jobs one after another (n_jobs=1) or in n_jobs processes with their own threads.

    SIGTERM or SIGINT lets the runs in flight checkpoint, starts no new run and raises
    SweepStopped once they have stopped."""
    with _stop_requests() as stop:
        if n_jobs <= 1:
            out = []
            for job in tqdm(jobs, desc="sweep", disable=not progress):
                if stop:
                    break
                out.append(RunJob(job, results, data)())
        else:
            out = _run_pool(jobs, results, data, n_jobs, progress, stop)
    finished = sum(o.get("status") == "done" for o in out)
    if stop:
        raise SweepStopped(stop["signal"], out, len(jobs) - finished)
    return out


def _run_pool(
    jobs: list[Job], results: Any, data: Any, n_jobs: int, progress: bool, stop: dict[str, int]
) -> list[dict[str, Any]]:
    threads = max(1, (os.cpu_count() or 1) // n_jobs)
    ctx = mp.get_context("spawn")
    out: list[dict[str, Any]] = []
    with cf.ProcessPoolExecutor(n_jobs, mp_context=ctx) as pool:
        futures = [pool.submit(_run_in_process, j, results, data, threads) for j in jobs]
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


def run_debug(jobs: list[Job], results: Any, data: Any) -> list[dict[str, Any]]:
    """Run jobs in this process, raising the first error (for debugging a plugin)."""
    return [RunJob(j, results, data, raise_errors=True)() for j in jobs]


@dataclass(frozen=True)
class NodeKind:
    """What one kind of node of a partition offers (a line of `sinfo`)."""

    partition: str
    default: bool
    cpus: int
    mem_mb: int
    gpus: int
    max_min: float  # the partition's time limit in minutes (inf: none)


def parse_sinfo(text: str) -> list[NodeKind]:
    """Parse `sinfo -h -o "%P|%c|%m|%G|%l"` lines into NodeKinds."""
    out = []
    for line in text.strip().splitlines():
        parts = line.strip().split("|")
        if len(parts) != 5:
            continue
        part, cpus, mem, gres, limit = parts
        gpus = sum(int(m.group(1)) for m in re.finditer(r"gpu(?::[^:,()]+)?:(\d+)", gres))
        out.append(
            NodeKind(
                partition=part.rstrip("*"),
                default=part.endswith("*"),
                cpus=int(cpus.rstrip("+") or 0),
                mem_mb=int(mem.rstrip("+") or 0),
                gpus=gpus,
                max_min=_minutes(limit),
            )
        )
    return out


def _minutes(limit: str) -> float:
    """Return a Slurm time limit in minutes: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS,
    or infinite."""
    if limit.strip() in ("infinite", "UNLIMITED", "n/a", ""):
        return math.inf
    days, dash, rest = limit.strip().rpartition("-")
    f = [int(x) for x in rest.split(":")]
    if dash:  # D-HH[:MM[:SS]]
        f += [0] * (3 - len(f))
        return int(days) * 1440 + f[0] * 60 + f[1] + f[2] / 60
    if len(f) == 3:
        return f[0] * 60 + f[1] + f[2] / 60
    return f[0] + (f[1] / 60 if len(f) == 2 else 0)


def check_request(opts: SlurmOptions, nodes: list[NodeKind]) -> None:
    """Raise UserError (one line) when no node of the chosen partition (opts.partition, else
    the default one) can hold one array task: CPUs, memory, GPUs or the time limit."""
    if not nodes:
        return  # nothing known about the cluster: Slurm itself will judge
    names = sorted({n.partition for n in nodes})
    part = opts.partition or next((n.partition for n in nodes if n.default), names[0])
    kinds = [n for n in nodes if n.partition == part]
    if not kinds:
        raise UserError(did_you_mean("Slurm partition", part, names))
    wants = [
        ("CPUs", opts.cpus, max(n.cpus for n in kinds), "--cpus"),
        ("GB of memory", opts.mem_gb or 0, max(n.mem_mb for n in kinds) / 1024, "--mem-gb"),
        ("GPUs", opts.gpus, max(n.gpus for n in kinds), "--gpus"),
        ("minutes", opts.time_min, max(n.max_min for n in kinds), "--time"),
    ]
    for what, asked, most, flag in wants:
        if asked > most:
            raise UserError(
                f"no node of Slurm partition {part!r} offers {asked:.4g} {what} (at most "
                f"{most:.4g}); lower {flag} or choose another --partition"
            )


def cluster_nodes() -> list[NodeKind]:
    """Return the node kinds `sinfo` reports, or [] when sinfo cannot be run."""
    import subprocess

    try:
        out = subprocess.run(
            ["sinfo", "-h", "-o", "%P|%c|%m|%G|%l"], capture_output=True, text=True, timeout=20
        )
    except (OSError, subprocess.SubprocessError):
        return []
    return parse_sinfo(out.stdout) if out.returncode == 0 else []


def default_resources(jobs: list[Job]) -> tuple[int, float]:
    """Return (CPUs, GB of memory) one array task of `jobs` needs by default: the runs' torch
    threads (1 at the smoke and cpu profiles; 4 when a profile leaves it to torch) and 4 GB
    per CPU."""
    threads = max((int(j.spec.train.get("num_threads", 0)) for j in jobs), default=0)
    cpus = threads if threads > 0 else 4
    return cpus, 4.0 * cpus


def max_array_size() -> int:
    """Return the cluster's MaxArraySize - 1 (the largest usable chunk), 1000 if unknown."""
    import subprocess

    try:
        out = subprocess.run(
            ["scontrol", "show", "config"], capture_output=True, text=True, timeout=20
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return 1000
    for line in out.splitlines():
        if line.strip().startswith("MaxArraySize"):
            return max(1, int(line.split("=")[1]) - 1)
    return 1000


def submit_slurm(
    jobs: list[Job],
    results: Any,
    data: Any,
    folder: Path,
    opts: SlurmOptions,
    cluster: str = "slurm",
) -> list[submitit.Job]:
    """Submit jobs as Slurm job arrays (chunks no larger than the array limit) and return them;
    `cluster="local"` runs them through submitit's local executor instead (same code path)."""
    if not jobs:
        return []
    if cluster == "slurm":
        check_request(opts, cluster_nodes())
    executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
    params: dict[str, Any] = {"timeout_min": opts.time_min, "name": "mp1bench"}
    if opts.gpus:
        params["gpus_per_node"] = opts.gpus
    if opts.mem_gb:
        params["mem_gb"] = opts.mem_gb
    if cluster == "slurm":
        params.update(
            cpus_per_task=opts.cpus,
            slurm_array_parallelism=opts.array_parallelism,
            slurm_signal_delay_s=opts.signal_delay_s,
        )
        if opts.partition:
            params["slurm_partition"] = opts.partition
        if opts.extra:
            params["slurm_additional_parameters"] = dict(opts.extra)
    try:
        executor.update_parameters(**params)
    except Exception as exc:
        raise UserError(f"bad Slurm parameters: {exc}") from exc
    submitted: list[submitit.Job] = []
    chunk = max_array_size() if cluster == "slurm" else len(jobs)
    for i in range(0, len(jobs), chunk):
        with executor.batch():
            handles = [
                executor.submit(RunJob(j, results, data, opts.cpus)) for j in jobs[i : i + chunk]
            ]
        submitted.extend(handles)
    return submitted
