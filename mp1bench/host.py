"""The machine and process a run is on: where it ran (`where`), and the signals that ask it
to stop (`stop_signals`)."""

from __future__ import annotations

import os
import platform
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch


def where() -> dict[str, Any]:
    """Return the host, Python and torch versions, Slurm ids and GPU of this process."""
    info = {
        "host": platform.node(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }
    for key in ("SLURM_JOB_ID", "SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID"):
        if key in os.environ:
            info[key.lower()] = os.environ[key]
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name()
    return info


STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR2, signal.SIGINT)
_OPEN: list[dict[str, Any]] = []  # the flags of this process's open stop_signals, outermost first


@contextmanager
def stop_signals(
    signals: tuple[int, ...] = STOP_SIGNALS, hand_on: bool = True
) -> Iterator[dict[str, Any]]:
    """Record SIGTERM / SIGUSR2 / SIGINT (`signals`) in the yielded dict instead of dying (main
    thread only; the run checkpoints at the end of its epoch and stops); on leaving, a recorded
    signal is passed to the handler that was installed before (submitit's requeue handler,
    for instance), unless `hand_on` is false.

    The contexts nest: one opened while an enclosing one has already recorded a signal (a
    SIGTERM that came while a sweep was starting the run) holds that signal from the start, so
    the run inside stops at its first check instead of training to its end."""
    flag: dict[str, Any] = {}
    for outer in reversed(_OPEN):
        if "signal" in outer:
            flag["signal"] = outer["signal"]
            break
    old: dict[int, Any] = {}
    try:
        for sig in signals:
            old[sig] = signal.signal(sig, lambda s, _f: flag.__setitem__("signal", s))
    except ValueError:  # not the main thread: signals stay as they are
        pass
    _OPEN.append(flag)
    try:
        yield flag
        if hand_on and "signal" in flag:  # hand it on (submitit requeues from our checkpoint)
            previous = old.get(flag["signal"])
            if callable(previous):
                previous(flag["signal"], None)
    finally:
        del _OPEN[next(i for i, f in enumerate(_OPEN) if f is flag)]
        for sig, handler in old.items():
            signal.signal(sig, handler)


def device_name(device: torch.device | str) -> str:
    """Return a human-readable name of the device (GPU name, or the CPU model)."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "cpu"
