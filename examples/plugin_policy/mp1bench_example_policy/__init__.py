"""An example mp1bench plugin: a deterministic regression ("bc") policy on the shared U-Net."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig


@dataclass(frozen=True)
class BCConfig(UnetPolicyConfig):
    """The shared U-Net sizes, smaller by default so that the example trains on a CPU."""

    down_dims: tuple[int, ...] = (64, 128)
    blocks_per_level: int = 1
    mid_blocks: int = 1


class BCPolicy(UnetPolicy):
    """Regresses the action sequence from a zero input at time 0: one evaluation to act."""

    name = "example_bc"
    config_class = BCConfig

    @property
    def nfe(self) -> int:
        return 1

    def _regress(self, cond: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        zeros = torch.zeros_like(like)
        return self.net(zeros, torch.zeros(like.shape[0], device=like.device), cond)

    def loss(self, action: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, dict]:
        loss = F.mse_loss(self._regress(cond, action), action)
        return loss, {"loss": loss.item()}

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        return self._regress(cond, noise)
