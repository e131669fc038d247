"""The shared parts of every U-Net point-cloud policy: encoder, U-Net, normalisation, chunking.
A method subclasses `UnetPolicy` and writes only its objective (`loss`) and sampler (`sample`)."""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import torch

from mp1bench.errors import UserError
from mp1bench.nn.encoder import ObsEncoder
from mp1bench.nn.unet import ConditionalUnet1D
from mp1bench.policy import Batch, Policy, Shapes


@dataclass(frozen=True)
class UnetPolicyConfig:
    """Network sizes shared by the U-Net policies; the defaults are DP3's (about 255M)."""

    down_dims: tuple[int, ...] = (512, 1024, 2048)
    kernel_size: int = 5
    n_groups: int = 8
    time_embed_dim: int = 128
    blocks_per_level: int = 2
    mid_blocks: int = 2
    point_dim: int = 64
    state_sizes: tuple[int, ...] = (64, 64)
    time_scale: float = 1.0  # network times are t * time_scale


class UnetPolicy(Policy):
    """Encoder + ConditionalUnet1D + normaliser; subclasses give `loss` and `sample`."""

    n_times: ClassVar[int] = 1

    def __init__(self, config: UnetPolicyConfig, shapes: Shapes) -> None:
        super().__init__(config, shapes)
        if shapes.horizon % 2 ** (len(config.down_dims) - 1):
            raise UserError(
                f"horizon {shapes.horizon} must be divisible by 2^{len(config.down_dims) - 1}"
            )
        if any(d % config.n_groups for d in config.down_dims):
            raise UserError(
                f"policy.down_dims={list(config.down_dims)} must all be divisible by"
                f" policy.n_groups={config.n_groups}"
            )
        self.encoder = ObsEncoder(
            shapes.agent_pos_dim, shapes.n_obs_steps, config.point_dim, config.state_sizes
        )
        self.unet = ConditionalUnet1D(
            input_dim=shapes.action_dim,
            cond_dim=self.encoder.out_dim,
            n_times=self.n_times,
            time_embed_dim=config.time_embed_dim,
            down_dims=tuple(config.down_dims),
            kernel_size=config.kernel_size,
            n_groups=config.n_groups,
            blocks_per_level=config.blocks_per_level,
            mid_blocks=config.mid_blocks,
        )

    def net(self, sample: torch.Tensor, times: torch.Tensor, cond: torch.Tensor, **kw):
        """Run the U-Net with times (B,) or (B, k) in [0, 1] scaled by `time_scale`."""
        return self.unet(sample, times * self.config.time_scale, cond, **kw)

    def encode(self, obs: Batch) -> torch.Tensor:
        """Return the condition (B, C) of the first n_obs_steps of an observation window."""
        to = self.shapes.n_obs_steps
        points = self.normalizer.normalize("point_cloud", obs["point_cloud"][:, :to])
        state = self.normalizer.normalize("agent_pos", obs["agent_pos"][:, :to])
        return self.encoder(points, state)

    def compute_loss(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        action = self.normalizer.normalize("action", batch["action"])
        return self.loss(action, self.encode(batch))

    def predict_action(self, obs: Batch, generator: torch.Generator | None = None) -> torch.Tensor:
        with torch.inference_mode():
            cond = self.encode(obs)
            b = cond.shape[0]
            noise = torch.randn(
                (b, self.shapes.horizon, self.shapes.action_dim),
                generator=generator,
                device=cond.device,
                dtype=cond.dtype,
            )
            action = self.normalizer.unnormalize("action", self.sample(cond, noise))
            start = self.shapes.n_obs_steps - 1
            return action[:, start : start + self.shapes.n_action_steps]

    @abstractmethod
    def loss(self, action: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """Return (loss, logs) for normalised actions (B, H, Da) under conditions (B, C)."""

    @abstractmethod
    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Return normalised action sequences (B, H, Da) drawn from `noise` under `cond`."""
