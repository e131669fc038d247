"""The global random states a training run draws from: saved into checkpoints, restored on
resume, and kept apart from evaluation (`isolated_rng`)."""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch


def rng_states() -> dict[str, Any]:
    """Return every global random state the training loop draws from (torch CPU and CUDA,
    numpy, Python) as checkpointable values (tensors, lists, ints)."""
    np_state = np.random.get_state()
    out = {
        "rng": torch.get_rng_state(),
        "np_rng": [np_state[0], np_state[1].tolist(), *map(float, np_state[2:])],
        "py_rng": list(random.getstate()),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        out["cuda_rng"] = torch.cuda.get_rng_state_all()
    return out


def set_rng_states(ckpt: dict[str, Any]) -> None:
    """Restore the random states saved by `rng_states` (older checkpoints: torch's only)."""
    torch.set_rng_state(ckpt["rng"])
    if "np_rng" in ckpt:
        name, keys, pos, has_gauss, cached = ckpt["np_rng"]
        np.random.set_state(
            (name, np.asarray(keys, dtype=np.uint32), int(pos), int(has_gauss), cached)
        )
    if "py_rng" in ckpt:
        version, state, gauss = ckpt["py_rng"]
        random.setstate((version, tuple(state), gauss))
    set_cuda_rng_states(ckpt.get("cuda_rng", []))


def set_cuda_rng_states(states: list[torch.Tensor]) -> None:
    """Restore the saved CUDA generators on the GPUs there are now, one per visible GPU: with
    fewer GPUs than saved the extra states are dropped, with more (or a checkpoint made on a
    CPU) the others keep their seeded state; on a CPU-only machine nothing is restored."""
    if not torch.cuda.is_available():
        return
    for device, state in enumerate(states[: torch.cuda.device_count()]):
        torch.cuda.set_rng_state(state.cpu(), device)


@contextmanager
def isolated_rng() -> Iterator[None]:
    """Run the block with the global random states saved and restored around it."""
    saved = rng_states()
    try:
        yield
    finally:
        set_rng_states(saved)
