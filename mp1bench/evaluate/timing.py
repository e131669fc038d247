"""Wall times of policy calls, synchronised with the device so a GPU's queued work counts."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch


def sync(device: torch.device) -> None:
    """Wait for `device`'s queued work (a CUDA device; nothing on a CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn: Callable[[], Any], device: torch.device) -> tuple[Any, float]:
    """Return (fn(), its wall time in ms), synchronised."""
    sync(device)
    start = time.perf_counter()
    out = fn()
    sync(device)
    return out, (time.perf_counter() - start) * 1e3


def time_calls(fn: Callable[[], Any], device: torch.device, warmup: int, reps: int) -> np.ndarray:
    """Return `reps` wall times (ms) of `fn()` after `warmup` untimed calls, synchronised."""
    for _ in range(warmup):
        fn()
    sync(device)
    out = np.empty(reps)
    for i in range(reps):
        sync(device)
        start = time.perf_counter()
        fn()
        sync(device)
        out[i] = (time.perf_counter() - start) * 1e3
    return out
