"""A run's numerical precision (`train.precision`): fp32, tf32 (TF32 matmuls and convolutions
on GPUs that have it) or bf16 (autocast for the network, its outputs, the targets and the
losses in fp32). TF32 is set from the setting every time, never left to torch's defaults
(cuDNN convolutions default to TF32)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import torch

from mp1bench.config import PRECISIONS

_TF32_SWITCHES = (  # torch's per-backend fp32 precision settings ("ieee" or "tf32")
    torch.backends.cuda.matmul,
    torch.backends.cudnn.conv,
    torch.backends.cudnn.rnn,
)


@contextlib.contextmanager
def precision_flags(precision: str) -> Iterator[None]:
    """Run the block with TF32 on for matmuls and cuDNN exactly when `precision` is "tf32"
    (restored after); raises ValueError for an unknown precision."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; known: {', '.join(PRECISIONS)}")
    saved = [s.fp32_precision for s in _TF32_SWITCHES]
    try:
        for switch in _TF32_SWITCHES:
            switch.fp32_precision = "tf32" if precision == "tf32" else "ieee"
        yield
    finally:
        for switch, value in zip(_TF32_SWITCHES, saved):
            switch.fp32_precision = value


def tf32_in_effect() -> dict[str, str]:
    """Return the fp32 precision each backend uses now ({"matmul", "conv", "rnn"})."""
    return dict(zip(("matmul", "conv", "rnn"), (s.fp32_precision for s in _TF32_SWITCHES)))


def autocast(precision: str, device: torch.device) -> Any:
    """Return the autocast context of `precision` on `device`: bfloat16 for "bf16", else none."""
    if precision != "bf16":
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def at_least_fp32(tensor: torch.Tensor) -> torch.Tensor:
    """Return `tensor` upcast to fp32 when it is of a half type (bf16, fp16), else itself."""
    return tensor.float() if tensor.dtype in (torch.bfloat16, torch.float16) else tensor


def in_fp32(tensor: torch.Tensor) -> Any:
    """Return a context in which ops on `tensor`'s device run in fp32 even inside autocast
    (the targets and losses of a bf16 run)."""
    kind = tensor.device.type
    if kind in ("cuda", "cpu") and torch.is_autocast_enabled(kind):
        return torch.autocast(kind, enabled=False)
    return contextlib.nullcontext()
