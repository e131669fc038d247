"""One job run, written once: the CLI's `train` and every executor (debug, local, Slurm) call
`run_one`. It holds the run's lock, checks the device, trains the run (with the inference-only
variants its experiments evaluate right after training) or re-evaluates a finished one from
its weights, records a failure, and says what happened as an `Outcome`, whose `exit_code`
is what a command exits with."""

from __future__ import annotations

import dataclasses
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mp1bench import train as training
from mp1bench.devices import training_device
from mp1bench.errors import UserError
from mp1bench.grid import Job, runtime_variants
from mp1bench.host import where
from mp1bench.pretrained import reevaluate
from mp1bench.profiles import configs_of
from mp1bench.records import RunRecords
from mp1bench.records.lock import RunBusy
from mp1bench.train import Preempted

EXIT_CODES = {"done": 0, "failed": 1, "busy": 2, "refused": 2, "preempted": 3}
"""What a command exits with after one run: 0 done; 1 the run failed (a non-finite loss, a
method's own bug: its traceback is in the run's error record); 2 bad input or a run another
process holds (one line); 3 stopped by a signal after a checkpoint (the same command resumes)."""


@dataclass(frozen=True)
class Outcome:
    """What became of one job: `status` done | busy | preempted | failed | refused (bad input:
    a UserError or an OSError such as a full disk, the user's to mend), its error in one line,
    the finished run's summary, whether a failure record was written, and the exception
    behind a failure (`cause`, for a command that re-raises bad input as its one line)."""

    run_id: str
    variant: str
    status: str
    error: str = ""
    summary: dict[str, Any] | None = None
    recorded: bool = False
    cause: BaseException | None = field(default=None, compare=False, repr=False)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]

    def as_dict(self) -> dict[str, Any]:
        """Return {"run_id", "variant", "status", "error"} (a refused job counts as failed)."""
        status = "failed" if self.status == "refused" else self.status
        out = {"run_id": self.run_id, "variant": self.variant, "status": status}
        return {**out, "error": self.error} if self.error else out


def run_one(
    job: Job,
    results: str | Path | None = None,
    data: str | Path | None = None,
    runtime: Sequence[str] = (),
    progress: bool = False,
    raise_errors: bool = False,
    record_refusals: bool = True,
) -> Outcome:
    """Run `job` under `runtime` settings (where and how fast: device, threads, logger, ...;
    never part of the run id) and return its Outcome. A training job trains (or resumes, or
    finds finished) its run; a variant job trains its run first if needed, then re-evaluates
    its weights under the variant's settings. `raise_errors` re-raises a failure (a debug
    sweep); with `record_refusals` off (a command whose user sees the line), a fresh run
    refused on bad input leaves nothing, not even a failure record."""
    spec, runtime = job.spec, [*job.settings, *runtime]  # the caller's settings win
    records = RunRecords.of(spec.run_id, results)
    summary = None
    try:
        device = configs_of(spec, runtime)[1].device  # runtime values checked first
        with records.lock():
            if not job.runtime or not records.done:
                training_device(spec, device)  # a full-scale run on a CPU only when asked
                variants = runtime_variants(spec)  # the grids' inference-only cells of this run
                summary = training.train(
                    spec, results=results, data=data, runtime=runtime, progress=progress,
                    variants=variants,
                )  # fmt: skip
            if job.runtime:
                reevaluate(spec, job.variant, [*job.runtime, *runtime], results, progress)
    except RunBusy as exc:
        return Outcome(spec.run_id, job.variant, "busy", str(exc))
    except Preempted as exc:  # checkpointed; the same command resumes it
        return Outcome(spec.run_id, job.variant, "preempted", str(exc))
    except Exception as exc:
        if raise_errors:
            raise
        return _failed(job, records, exc, record_refusals)
    return Outcome(spec.run_id, job.variant, "done", summary=summary)


def _failed(job: Job, records: RunRecords, exc: Exception, record_refusals: bool) -> Outcome:
    """Return the Outcome of a failed job, its failure recorded: the training's in the run's
    error record, a variant's in the variant's; a fresh run refused on bad input (which left
    no folder) is recorded only with `record_refusals`."""
    refused = isinstance(exc, UserError | OSError)
    said = Outcome(job.spec.run_id, job.variant, "refused" if refused else "failed",
                   f"{type(exc).__name__}: {exc}", cause=exc)  # fmt: skip
    if refused and not record_refusals and not records.exists():
        return said  # bad input on a fresh run, which the trainer removed: nothing is left
    record = {
        "error": said.error,
        "traceback": traceback.format_exc(),
        "time": datetime.now(UTC).isoformat(),
        "where": where(),
    }
    try:
        records.write_error(record, job.variant if job.runtime else None)
    except OSError:  # a full disk or a read-only folder: the cause is still said
        return said
    return dataclasses.replace(said, recorded=True)
