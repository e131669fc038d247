"""Which GPU each local worker process of a sweep uses: the visible GPUs dealt out in turn, each
worker pinned to its own through CUDA_VISIBLE_DEVICES before CUDA starts."""

from __future__ import annotations

import os
from typing import Any

import torch


def visible_gpus() -> list[str]:
    """Return the ids of the GPUs this process may use: the entries of CUDA_VISIBLE_DEVICES
    when it is set (numbers or UUIDs) up to the first invalid one (CUDA hides it and every
    entry after it: "-1,0" is no GPU), else 0 .. device_count - 1 ([] without CUDA)."""
    listed = os.environ.get("CUDA_VISIBLE_DEVICES")
    if listed is not None:
        out = []
        for entry in (g.strip() for g in listed.split(",")):
            if not entry or entry.startswith("-"):
                break
            out.append(entry)
        return out
    return [str(i) for i in range(torch.cuda.device_count())] if torch.cuda.is_available() else []


def deal(n_workers: int, gpus: list[str]) -> list[str | None]:
    """Return the GPU of each of `n_workers` workers: `gpus` in turn (None for all without)."""
    return [gpus[i % len(gpus)] if gpus else None for i in range(n_workers)]


def pin_worker(slots: Any) -> None:
    """Pool initializer: take this worker's GPU from the queue `slots` and make it the only
    one CUDA (and EGL rendering, which follows CUDA_VISIBLE_DEVICES) sees here."""
    gpu = slots.get()
    if gpu is not None:
        os.environ["CUDA_VISIBLE_DEVICES"] = gpu
