"""Exponential moving average of a model's weights with the released code's warm-up schedule."""

from __future__ import annotations

import copy

import torch
from torch import nn


def ema_decay(update: int, power: float = 0.75, max_value: float = 0.9999) -> float:
    """Return the decay of 0-based update `update` as MP1's and DP3's EMAModel compute it:
    0 for the first two updates (update <= 1), else min(max_value, 1 - update^-power)."""
    if update <= 1:
        return 0.0
    return min(max_value, max(0.0, 1.0 - update**-power))


class EMA:
    """Holds an averaged copy of a model; `update(model)` once per optimisation step."""

    def __init__(self, model: nn.Module, power: float = 0.75, max_value: float = 0.9999) -> None:
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.power = power
        self.max_value = max_value
        self.step = 0

    @torch.no_grad()
    def update(self, model: nn.Module) -> float:
        """Blend `model` into the average, avg += (1 - decay) (p - avg), as one fused
        multi-tensor lerp (one pass over the weights, not one launch per tensor nor a mul_ and
        an add_ pass; the same numbers to rounding, and exactly p at decay 0); return the decay
        used. Reads nothing back from the device."""
        decay = ema_decay(self.step, self.power, self.max_value)
        avg = list(self.model.parameters())
        if avg:
            torch._foreach_lerp_(avg, [p.detach() for p in model.parameters()], 1.0 - decay)
        buffers = list(self.model.buffers())
        if buffers:
            torch._foreach_copy_(buffers, list(model.buffers()))
        self.step += 1
        return decay

    def state_dict(self) -> dict:
        """Return the averaged weights and the step counter."""
        return {"model": self.model.state_dict(), "step": self.step}

    def load_state_dict(self, state: dict) -> None:
        """Restore what `state_dict` returned."""
        self.model.load_state_dict(state["model"])
        self.step = int(state["step"])
