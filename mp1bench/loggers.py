"""Optional experiment loggers that mirror a run's losses and evaluations to TensorBoard or
Weights & Biases. The run folder stays the source of truth: a logger only copies what the
trainer writes there, and a run without one is complete.

Chosen by the runtime setting `logger=none|tensorboard|wandb` (not part of the run id), or by
$MP1BENCH_LOGGER when that is left at none, so a whole sweep can be mirrored."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from mp1bench.errors import UserError

KINDS = ("none", "tensorboard", "wandb")


class RunLogger(Protocol):
    """What the trainer calls: scalars per training step, one record per evaluation."""

    def log_train(self, step: int, logs: Mapping[str, float]) -> None: ...

    def log_eval(self, step: int, record: Mapping[str, Any]) -> None: ...

    def close(self) -> None: ...


class NullLogger:
    """Logs nothing (the default)."""

    def log_train(self, step: int, logs: Mapping[str, float]) -> None:
        """Do nothing."""

    def log_eval(self, step: int, record: Mapping[str, Any]) -> None:
        """Do nothing."""

    def close(self) -> None:
        """Do nothing."""


def eval_scalars(record: Mapping[str, Any]) -> dict[str, float]:
    """Return the numeric, non-boolean top-level entries of an evaluation record."""
    return {
        f"eval/{k}": float(v)
        for k, v in record.items()
        if isinstance(v, int | float) and not isinstance(v, bool)
    }


class TensorBoardLogger:
    """Event files under <run>/tensorboard/ through torch.utils.tensorboard."""

    def __init__(self, run_path: Path) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as exc:
            raise UserError(
                "logger=tensorboard needs the tensorboard package: pip install 'mp1bench[loggers]'"
            ) from exc
        self.writer = SummaryWriter(log_dir=str(run_path / "tensorboard"))

    def log_train(self, step: int, logs: Mapping[str, float]) -> None:
        """Write every training scalar under train/."""
        for key, value in logs.items():
            self.writer.add_scalar(f"train/{key}", value, step)

    def log_eval(self, step: int, record: Mapping[str, Any]) -> None:
        """Write the evaluation's scalars under eval/."""
        for key, value in eval_scalars(record).items():
            self.writer.add_scalar(key, value, step)
        self.writer.flush()

    def close(self) -> None:
        """Flush and close the event file."""
        self.writer.close()


class WandbLogger:
    """A wandb run with the run id as its id (a resumed run continues it), offline unless
    $WANDB_MODE says otherwise; files under <run>/wandb/."""

    def __init__(self, run_path: Path, run_id: str, config: Mapping[str, Any]) -> None:
        try:
            import wandb
        except ImportError as exc:
            raise UserError(
                "logger=wandb needs the wandb package: pip install 'mp1bench[loggers]'"
            ) from exc
        self.run = wandb.init(
            project=os.environ.get("WANDB_PROJECT", "mp1bench"),
            id=run_id,
            name=run_id,
            dir=str(run_path),
            config=dict(config),
            mode=os.environ.get("WANDB_MODE", "offline"),
            resume="allow",
        )

    def log_train(self, step: int, logs: Mapping[str, float]) -> None:
        """Log every training scalar under train/."""
        self.run.log({f"train/{k}": v for k, v in logs.items()}, step=step)

    def log_eval(self, step: int, record: Mapping[str, Any]) -> None:
        """Log the evaluation's scalars under eval/."""
        self.run.log(eval_scalars(record), step=step)

    def close(self) -> None:
        """Finish the wandb run."""
        self.run.finish()


def make_logger(kind: str, run_path: Path, run_id: str, config: Mapping[str, Any]) -> RunLogger:
    """Return the logger `kind` ("none" defers to $MP1BENCH_LOGGER) for one run folder.

    Raises UserError for an unknown kind or a logger whose package is not installed."""
    if kind == "none":
        kind = os.environ.get("MP1BENCH_LOGGER", "none") or "none"
    if kind not in KINDS:
        raise UserError(f"unknown logger {kind!r}; choose one of {', '.join(KINDS)}")
    if kind == "tensorboard":
        return TensorBoardLogger(run_path)
    if kind == "wandb":
        return WandbLogger(run_path, run_id, config)
    return NullLogger()
