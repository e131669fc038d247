"""The device a run trains or is evaluated on: `choose_device` for a setting's name, and
`training_device`, which also refuses what cannot run there (a full-scale profile on a CPU
without asking, a precision the device lacks)."""

from __future__ import annotations

import torch

from mp1bench.config import RunSpec
from mp1bench.errors import UserError
from mp1bench.profiles import load_profile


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
    epoch at 255M parameters), for precision tf32 on a CPU (it has none), for bf16 on a GPU
    without bfloat16 (before Ampere), or as choose_device. bf16 on a CPU runs (autocast; about
    0.6x of an fp32 step at the cpu profile's size, `make bench-train`)."""
    device = choose_device(name)
    precision = spec.train.get("precision", "fp32")
    if device.type == "cpu" and name != "cpu" and load_profile(spec.profile).full_scale:
        raise UserError(
            f"profile {spec.profile} is full scale and torch sees no CUDA device here: train "
            "it on a GPU node (Slurm: --gpus 1, this profile's default) or give device=cpu to "
            "train on the CPU anyway"
        )
    if device.type == "cpu" and precision == "tf32":
        raise UserError("train.precision=tf32 needs a CUDA device; on a CPU use fp32 or bf16")
    if device.type == "cuda" and precision == "bf16" and not torch.cuda.is_bf16_supported():
        raise UserError("train.precision=bf16: this GPU has no bfloat16; use fp32 or tf32")
    return device
