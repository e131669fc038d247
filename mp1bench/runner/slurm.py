"""The Slurm executor: requests checked against `sinfo` before submission, default resources
per profile, and job arrays through submitit (each task a re-entrant `RunJob`, requeued from
its checkpoint on timeout or pre-emption)."""

from __future__ import annotations

import math
import re
import subprocess
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import submitit

from mp1bench.config import did_you_mean
from mp1bench.errors import UserError
from mp1bench.profiles import load_profile
from mp1bench.runner import Job
from mp1bench.runner.executors import RunJob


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
    # time_min came from the cost model: lowered to the partition's limit rather than refused
    # (a run that outlives its task requeues from its checkpoint)
    fit_time: bool = False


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
    try:
        out = subprocess.run(
            ["sinfo", "-h", "-o", "%P|%c|%m|%G|%l"], capture_output=True, text=True, timeout=20
        )
    except (OSError, subprocess.SubprocessError):
        return []
    return parse_sinfo(out.stdout) if out.returncode == 0 else []


def default_resources(jobs: list[Job]) -> tuple[int, float, int]:
    """Return (CPUs, GB of memory, GPUs) one array task of `jobs` needs by default: the runs'
    torch threads (1 at the smoke and cpu profiles; 4 when a profile leaves it to torch), 4 GB
    per CPU, and one GPU when a run is of a full-scale profile (paper, released)."""
    threads = max((int(j.spec.train.get("num_threads", 0)) for j in jobs), default=0)
    cpus = threads if threads > 0 else 4
    gpus = int(any(load_profile(p).full_scale for p in {j.spec.profile for j in jobs}))
    return cpus, 4.0 * cpus, gpus


def partition_minutes(opts: SlurmOptions, nodes: list[NodeKind]) -> float:
    """Return the time limit of the partition `opts` asks for (inf when unknown)."""
    part = opts.partition or next((n.partition for n in nodes if n.default), None)
    return max((n.max_min for n in nodes if n.partition == part), default=math.inf)


def max_array_size() -> int:
    """Return the cluster's MaxArraySize - 1 (the largest usable chunk), 1000 if unknown."""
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
    device: str = "auto",
) -> list[submitit.Job]:
    """Submit jobs as Slurm job arrays (chunks no larger than the array limit), each run with
    train.device `device`, and return them; `cluster="local"` runs them through submitit's
    local executor instead (same code path)."""
    if not jobs:
        return []
    if cluster == "slurm":
        nodes = cluster_nodes()
        if opts.fit_time:
            opts = replace(opts, time_min=int(min(opts.time_min, partition_minutes(opts, nodes))))
        check_request(opts, nodes)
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
                executor.submit(RunJob(j, results, data, opts.cpus, device=device))
                for j in jobs[i : i + chunk]
            ]
        submitted.extend(handles)
    return submitted
