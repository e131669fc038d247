"""Where a run's training starts: from epoch 0, or from its checkpoint (weights, optimiser,
schedule, EMA, random states and counters), the records cut back to match. A checkpoint of
another run is refused; one past an evaluation the records lost restarts the run."""

from __future__ import annotations

import logging
import time
from typing import Any

from mp1bench.config import TrainConfig, eval_epochs
from mp1bench.errors import UserError
from mp1bench.records import RunRecords
from mp1bench.rng import set_rng_states
from mp1bench.train.steps import Loop

log = logging.getLogger(__name__)


def resume(loop: Loop, records: RunRecords, cfg: TrainConfig) -> None:
    """Set `loop` (fresh) to where run `records` left off: its checkpoint's states and
    counters, else epoch 0 with the records of an attempt whose weights are gone (another
    machine) forgotten; then cut the training log back and note the evaluations still due."""
    wall_before = 0.0
    ckpt = usable_checkpoint(records, cfg)
    if ckpt is not None:
        _restore(loop, ckpt, records)
        loop.start, loop.step, wall_before = ckpt["epoch"] + 1, ckpt["step"], ckpt["wall_s"]
        loop.train_cpu_s = ckpt.get("train_cpu_s")  # None: a checkpoint from before it
        log.info("resuming %s from epoch %d", records.run_id, loop.start)
    else:
        if records.started():
            log.warning(
                "run %s has records but no checkpoint here (another machine?): it restarts "
                "from epoch 0 and its %d recorded evaluations are replaced",
                records.run_id,
                len(records.evaluations()),
            )
        records.forget()
    records.cut_log(loop.start)  # epochs trained after the checkpoint: logged again
    loop.due = set(eval_epochs(cfg)) - {ev.epoch for ev in records.evaluations()}
    loop.t0 = time.perf_counter() - wall_before


def _restore(loop: Loop, ckpt: dict[str, Any], records: RunRecords) -> None:
    """Load the checkpoint's weights, EMA, optimiser, schedule and random states into `loop`;
    UserError (one line) when it does not fit the run."""
    try:
        loop.policy.load_state_dict(ckpt["policy"])
        loop.ema.load_state_dict(ckpt["ema"])
        loop.opt.load_state_dict(ckpt["optimizer"])
        loop.sched.load_state_dict(ckpt["scheduler"])
        set_rng_states(ckpt)
    except (KeyError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise UserError(
            f"checkpoint {records.checkpoint_path} does not fit this run "
            f"({type(exc).__name__}: {first}); delete it to restart the run"
        ) from exc


def usable_checkpoint(records: RunRecords, cfg: TrainConfig) -> dict[str, Any] | None:
    """Return the run's checkpoint, or None when there is none or when an evaluation due
    before its epoch is not recorded (records lost while the weights stayed: the weights of
    that epoch are gone, so the run restarts, with a warning, rather than finish without
    that evaluation). Raises UserError for a checkpoint of another run."""
    ckpt = records.load_checkpoint()
    if ckpt is None:
        return None
    owner = ckpt.get("run_id")
    if owner is not None and owner != records.run_id:
        raise UserError(
            f"{records.checkpoint_path} is run {owner}'s checkpoint, not run "
            f"{records.run_id}'s; move it away"
        )
    lost = records.missing(cfg, upto=ckpt["epoch"])
    if not lost:
        return ckpt
    log.warning(
        "run %s: the checkpoint is at epoch %d but the evaluations of epochs %s are not "
        "recorded; it restarts from epoch 0 so that none is missing",
        records.run_id,
        ckpt["epoch"],
        ", ".join(map(str, lost)),
    )
    records.drop_checkpoint()
    return None
