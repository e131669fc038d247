"""The state of a run's training read from its folders: done, running, failed, partial or
pending, with how far it has got."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mp1bench.config import RunSpec, TrainConfig, apply_overrides, eval_epochs

if TYPE_CHECKING:
    from mp1bench.records.run import RunRecords


def run_state(records: RunRecords, spec: RunSpec) -> dict[str, Any]:
    """Return {"state": done|running|failed|partial|pending} of the run's training, with
    "evals" and "expected" (evaluations recorded and implied by its config), the last
    evaluation's "last_step" / "last_success", an unfinished run's "epoch" / "epochs" (the
    last epoch its training log holds, of its config's last), "success" (top-5) when done,
    "missing" (epochs without a record) for a finished run that is incomplete, "error" if
    failed."""
    cfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
    summary = records.summary()
    evals = records.evaluations()
    out: dict[str, Any] = {"evals": len(evals), "expected": len(eval_epochs(cfg))}
    if evals:
        out.update(last_step=evals[-1].step, last_success=evals[-1].success_rate)
    if summary is None and (epoch := records.last_epoch()) is not None:
        out.update(epoch=epoch, epochs=cfg.epochs)
    if summary is not None:
        lost = records.missing(cfg)
        return {"state": "done", **out, "success": summary.top5_mean, "missing": lost}
    if records.running():
        return {"state": "running", **out}
    if (error := records.error()) is not None:
        return {"state": "failed", "error": error}
    if records.has_checkpoint() or evals:
        return {"state": "partial", **out}
    return {"state": "pending"}
