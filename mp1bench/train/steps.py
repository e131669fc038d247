"""The steps of the training loop: the epochs evaluated, the device, the optimiser and
schedule, the loop's state and checkpoint, and one epoch of updates."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from diffusers.optimization import get_cosine_schedule_with_warmup

from mp1bench.config import TrainConfig
from mp1bench.devices import choose_device as choose_device  # re-exported
from mp1bench.devices import training_device as training_device
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.nn.precision import autocast, precision_flags
from mp1bench.rng import rng_states

STEP_CODE = 3
"""The training step's implementation, recorded in summary.json as `step_code`: 1 before the
fast paths; 2 with the live-taps convolution and MP1's JVP by hand; 3 also with the point
encoder's backward over the points its max-pool picked. The numbers are the same to rounding
(tests/integration/test_same_math.py); only the cost per step differs, which the sweep cost
model (runner/cost.py) takes into account."""


class NonFiniteLoss(RuntimeError):
    """The loss became NaN or infinite; the run stops with error.json."""


def _floats(logs: dict[str, Any]) -> dict[str, float]:
    """Return log values as Python floats (0-d tensors are read from the device here)."""
    return {k: float(v) for k, v in logs.items()}


def make_optimizer(policy: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Return AdamW over the policy's parameters; `fused_optimizer` uses torch's fused kernel
    (one pass per step: 4x faster than the per-parameter loop on CPU, equal to rounding)."""
    impl = {"fused": True} if cfg.fused_optimizer else {"foreach": False}
    return torch.optim.AdamW(
        policy.parameters(),
        lr=cfg.lr,
        betas=tuple(cfg.betas),
        weight_decay=cfg.weight_decay,
        **impl,
    )


def make_schedule(opt: torch.optim.Optimizer, cfg: TrainConfig, steps_per_epoch: int) -> Any:
    """Return the cosine schedule with warm-up over `schedule_epochs` (default: every epoch
    trained) of `steps_per_epoch` steps."""
    epochs = cfg.schedule_epochs or (cfg.epochs + 1)
    return get_cosine_schedule_with_warmup(opt, cfg.warmup_steps, epochs * steps_per_epoch)


@dataclass
class Loop:
    """The state of a training loop: what it trains, where it is, what it has evaluated."""

    policy: Any
    opt: torch.optim.Optimizer
    sched: Any
    ema: EMA
    logger: Any
    start: int = 0
    step: int = 0
    t0: float = 0.0
    due: set[int] = field(default_factory=set)  # epochs still to evaluate
    envs: list[Any] = field(default_factory=list)
    precision: str = "fp32"  # train.precision: fp32 | tf32 | bf16 (mp1bench.nn.precision)
    # CPU seconds the process spent in training epochs (all its threads; not evaluations,
    # pauses or other processes' load); None when resumed from a checkpoint without it
    train_cpu_s: float | None = 0.0

    def wall(self) -> float:
        return time.perf_counter() - self.t0

    def add_train_cpu(self, since: float) -> None:
        """Count the CPU time since `since` (a time.process_time()) as training time."""
        if self.train_cpu_s is not None:
            self.train_cpu_s += time.process_time() - since

    def checkpoint(self, epoch: int) -> dict[str, Any]:
        """Return the loop's state at the end of `epoch`, every tensor on the CPU (a plain
        torch.load reads it on a machine without a GPU)."""
        return host_copy(
            {
                "policy": self.policy.state_dict(),
                "ema": self.ema.state_dict(),
                "optimizer": self.opt.state_dict(),
                "scheduler": self.sched.state_dict(),
                **rng_states(),
                "epoch": epoch,
                "step": self.step,
                "wall_s": self.wall(),
                "train_cpu_s": self.train_cpu_s,
            }
        )


def host_copy(state: Any) -> Any:
    """Return `state` (dicts, lists, tuples of tensors and plain values) with every tensor
    copied to the CPU (CPU tensors as they are)."""
    if isinstance(state, torch.Tensor):
        return state.detach().cpu()
    if isinstance(state, dict):
        return {k: host_copy(v) for k, v in state.items()}
    if isinstance(state, list | tuple):
        return type(state)(host_copy(v) for v in state)
    return state


LOG_EVERY = 50
"""Steps between reads of the training logs from the device when a logger is on (one host
synchronisation per interval; none per step)."""


def train_epoch(
    loop: Loop, batches: Iterable[dict[str, torch.Tensor]], device: torch.device, epoch: int
) -> float:
    """Train one epoch of `batches` at `loop.precision`, advancing `loop.step`; return the mean
    loss. The losses stay on the device until the epoch ends (one host synchronisation per
    epoch, and with a logger one per LOG_EVERY steps; none per step); a non-finite loss raises
    NonFiniteLoss before anything of the epoch is checkpointed."""
    policy, opt, sched, logger = loop.policy, loop.opt, loop.sched, loop.logger
    policy.train()
    log_steps = not isinstance(logger, NullLogger)
    policy.diagnostics = log_steps
    losses, first = [], loop.step
    pending: list[tuple[int, dict[str, Any], float]] = []
    with precision_flags(loop.precision):
        for batch in batches:
            batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
            with autocast(loop.precision, device):
                loss, logs = policy.compute_loss(batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            loop.ema.update(policy)
            loop.step += 1
            losses.append(loss.detach())
            if log_steps:
                pending.append((loop.step, logs, sched.get_last_lr()[0]))
                if len(pending) >= LOG_EVERY:
                    _flush(logger, pending)
    _flush(logger, pending)
    values = torch.stack(losses).cpu().double().numpy()
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise NonFiniteLoss(
            f"loss is {values[bad[0]]} at epoch {epoch}, step {first + int(bad[0])}; "
            "lower the learning rate or check the data"
        )
    return float(np.mean(values))


def _flush(logger: Any, pending: list[tuple[int, dict[str, Any], float]]) -> None:
    """Log the buffered steps (step, logs, lr), their tensors read in one transfer; empty it."""
    where = [(i, k) for i, (_, logs, _) in enumerate(pending) for k, v in logs.items()]
    where = [(i, k) for i, k in where if isinstance(pending[i][1][k], torch.Tensor)]
    tensors = [pending[i][1][k].detach().float().reshape(()) for i, k in where]
    rows = [dict(logs) for _, logs, _ in pending]
    for (i, k), value in zip(where, torch.stack(tensors).tolist() if tensors else []):
        rows[i][k] = value
    for (step, _, lr), row in zip(pending, rows):
        logger.log_train(step, {**_floats(row), "lr": lr})
    pending.clear()
