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

from mp1bench.config import RunSpec, TrainConfig
from mp1bench.errors import UserError
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.profiles import load_profile
from mp1bench.rng import rng_states


class NonFiniteLoss(RuntimeError):
    """The loss became NaN or infinite; the run stops with error.json."""


def eval_epochs(cfg: TrainConfig) -> list[int]:
    """Return the epochs evaluated: those `eval_epochs` lists, or if it is empty 0, eval_every,
    2 eval_every, ...; and with `eval_last` the last one too.

    Epoch indices run from 0 to `cfg.epochs` inclusive: epochs=1000 evaluates 0, 200, ...,
    1000 (six evaluations at paper scale); the released code's loop (epochs=1004, eval_last
    off) evaluates the same six epochs and trains four more.
    """
    every = max(1, cfg.eval_every)
    epochs = set(cfg.eval_epochs) or set(range(0, cfg.epochs + 1, every))
    return sorted(epochs | {cfg.epochs} if cfg.eval_last else epochs)


def choose_device(name: str) -> torch.device:
    """Return the torch device for "auto", "cpu" or "cuda" (UserError if CUDA is absent)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("device=cuda asked for, but torch sees no CUDA device")
    return torch.device(name)


def training_device(spec: RunSpec, name: str) -> torch.device:
    """Return the device run `spec` trains on with train.device=`name`. Raises UserError when
    a full-scale profile would fall back to the CPU without device=cpu asked for (hours per
    epoch at 255M parameters), for precision tf32 or bf16 on a CPU (fp32 there), or as
    choose_device."""
    device = choose_device(name)
    precision = spec.train.get("precision", "fp32")
    if device.type == "cpu" and name != "cpu" and load_profile(spec.profile).full_scale:
        raise UserError(
            f"profile {spec.profile} is full scale and torch sees no CUDA device here: train "
            "it on a GPU node (Slurm: --gpus 1, this profile's default) or give device=cpu to "
            "train on the CPU anyway"
        )
    if device.type == "cpu" and precision != "fp32":
        raise UserError(f"train.precision={precision} needs a CUDA device; on a CPU use fp32")
    return device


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

    def wall(self) -> float:
        return time.perf_counter() - self.t0

    def checkpoint(self, epoch: int) -> dict[str, Any]:
        return {
            "policy": self.policy.state_dict(),
            "ema": self.ema.state_dict(),
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            **rng_states(),
            "epoch": epoch,
            "step": self.step,
            "wall_s": self.wall(),
        }


def train_epoch(
    loop: Loop, batches: Iterable[dict[str, torch.Tensor]], device: torch.device, epoch: int
) -> float:
    """Train one epoch of `batches`, advancing `loop.step`; return the mean loss. The losses
    stay on the device until the epoch ends (one host synchronisation per epoch, not per
    step); a non-finite loss raises NonFiniteLoss before anything of the epoch is
    checkpointed."""
    policy, opt, sched, logger = loop.policy, loop.opt, loop.sched, loop.logger
    policy.train()
    log_steps = not isinstance(logger, NullLogger)
    policy.diagnostics = log_steps
    losses, first = [], loop.step
    for batch in batches:
        batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
        loss, logs = policy.compute_loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        loop.ema.update(policy)
        loop.step += 1
        losses.append(loss.detach())
        if log_steps:
            logger.log_train(loop.step, {**_floats(logs), "lr": sched.get_last_lr()[0]})
    values = torch.stack(losses).cpu().double().numpy()
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise NonFiniteLoss(
            f"loss is {values[bad[0]]} at epoch {epoch}, step {first + int(bad[0])}; "
            "lower the learning rate or check the data"
        )
    return float(np.mean(values))
