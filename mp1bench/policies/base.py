"""The shared parts of every U-Net point-cloud policy: encoder, U-Net, normalisation, chunking.
A method subclasses `UnetPolicy` and writes only its objective (`loss`) and sampler (`sample`)."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from mp1bench.config import check_choice, check_positive
from mp1bench.errors import UserError
from mp1bench.interface import Batch, Policy, Shapes
from mp1bench.nn.encoder import ObsEncoder
from mp1bench.nn.tangent import unet_jvp
from mp1bench.nn.unet import TIME_COMBINES, ConditionalUnet1D
from mp1bench.policies.fast import FastPredict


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
    time_combine: str = "sum"  # k > 1 times: summed per-time encoders | "concat" (one MLP)

    def __post_init__(self) -> None:
        check_choice("policy", "time_combine", self.time_combine, TIME_COMBINES)
        for name in ("down_dims", "state_sizes"):
            sizes = getattr(self, name)
            if not sizes or any(int(s) < 1 for s in sizes):
                raise UserError(
                    f"policy.{name}={list(sizes)} must be a non-empty list of sizes >= 1"
                )
        for name in ("kernel_size", "n_groups", "time_embed_dim", "blocks_per_level", "point_dim"):
            if getattr(self, name) < 1:
                raise UserError(f"policy.{name}={getattr(self, name)} must be at least 1")
        if self.mid_blocks < 0:
            raise UserError(f"policy.mid_blocks={self.mid_blocks} must be >= 0")
        check_positive("policy", "time_scale", self.time_scale)
        bad = [d for d in self.down_dims if d % self.n_groups]
        if bad:
            raise UserError(
                f"policy.down_dims={list(self.down_dims)}: each size must be a multiple of "
                f"n_groups={self.n_groups} (GroupNorm)"
            )


class UnetPolicy(Policy):
    """Encoder + ConditionalUnet1D + normaliser; subclasses give `loss` and `sample`.

    A subclass writes: `name`, `config_class` (a frozen dataclass deriving from
    UnetPolicyConfig), the `nfe` property, `loss(action, cond) -> (loss, logs)` on normalised
    actions (B, H, Da) and the encoder's condition, and `sample(cond, noise) -> actions` from
    noise (B, H, Da) (normalised units); optionally `n_times` (how many times the U-Net takes,
    MP1: 2), `version` and `train_defaults`. Reserved (the base class's own): `net`, `unet`,
    `network`, `net_jvp`, `encoder`,
    `normalizer`, `config`, `shapes`, `compute_loss`, `predict_action`, `act`,
    `_predict_window`, `enable_fast_inference`, `disable_fast_inference`, `fast_inference`.
    """

    n_times: ClassVar[int] = 1
    _fast: FastPredict | None = None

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
            time_combine=config.time_combine,
        )

    @property
    def network(self) -> torch.nn.Module:
        """Return the U-Net: `nfe` counts its calls."""
        return self.unet

    def net(self, sample: torch.Tensor, times: torch.Tensor, cond: torch.Tensor, **kw):
        """Run the U-Net with times (B,) or (B, k) in [0, 1] scaled by `time_scale`."""
        return self.unet(sample, times * self.config.time_scale, cond, **kw)

    def net_jvp(
        self,
        sample: torch.Tensor,
        d_sample: torch.Tensor,
        times: torch.Tensor,
        d_times: torch.Tensor,
        cond: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (net(sample, times, cond), its derivative along (d_sample, d_times)) with the
        condition fixed, by hand (mp1bench.nn.tangent; no autograd graph)."""
        s = self.config.time_scale
        return unet_jvp(self.unet, sample, d_sample, times * s, d_times * s, cond)

    def encode(self, obs: Batch) -> torch.Tensor:
        """Return the condition (B, C) of the first n_obs_steps of an observation window."""
        to = self.shapes.n_obs_steps
        points = self.normalizer.normalize("point_cloud", obs["point_cloud"][:, :to])
        state = self.normalizer.normalize("agent_pos", obs["agent_pos"][:, :to])
        return self.encoder(points, state)

    def compute_loss(self, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        action = self.normalizer.normalize("action", batch["action"])
        return self.loss(action, self.encode(batch))

    def predict_action(
        self,
        obs: Batch,
        generator: torch.Generator | None = None,
        noise: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return actions (B, n_action_steps, Da) in env units: encode, sample, unnormalise.

        `obs` holds point_cloud (B, To, N, 3) and agent_pos (B, To, Ds) as tensors or numpy
        arrays (a numpy batch gives a numpy result). The initial noise is `noise` when given,
        else drawn from N(0, I) with `generator` (on the generator's device, then moved to the
        policy's). With `enable_fast_inference`, calls of the enabled batch size reuse a noise
        buffer and, where enabled, a CUDA graph or a compiled function; the numbers are those
        of the plain path for the same noise.
        """
        if any(isinstance(v, np.ndarray) for v in obs.values()):
            ref = self._param_like()
            tensors = {
                k: torch.as_tensor(v, dtype=ref.dtype, device=ref.device) for k, v in obs.items()
            }
            return self.predict_action(tensors, generator, noise).cpu().numpy()
        with torch.inference_mode():
            fast = self._fast
            if fast is not None and fast.accepts(obs, noise):
                return fast(obs, generator, noise)
            if noise is None:
                noise = self.draw_noise(obs["agent_pos"].shape[0], generator)
            return self._predict_window(obs["point_cloud"], obs["agent_pos"], noise)

    def act(self, obs: Batch, generators: Sequence[torch.Generator]) -> torch.Tensor:
        """Return actions for B episodes' windows, episode i's noise drawn from generators[i]:
        the noise `predict_action(obs[i], generator=generators[i])` would draw."""
        noise = torch.cat([self.draw_noise(1, g) for g in generators])
        return self.predict_action(obs, noise=noise)

    def noise_shape(self, b: int) -> tuple[int, int, int]:
        """Return the shape (B, H, Da) of the initial noise of a batch of b."""
        return (b, self.shapes.horizon, self.shapes.action_dim)

    def _param_like(self) -> torch.Tensor:
        return next(self.parameters())

    def draw_noise(self, b: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Return N(0, I) noise (B, H, Da) on the policy's device, drawn with `generator` on the
        generator's own device (the same numbers whichever device the policy is on)."""
        ref = self._param_like()
        device = generator.device if generator is not None else ref.device
        shape = self.noise_shape(b)
        noise = torch.randn(shape, generator=generator, device=device, dtype=ref.dtype)
        return noise.to(ref.device)

    def _predict_window(
        self, point_cloud: torch.Tensor, agent_pos: torch.Tensor, noise: torch.Tensor
    ) -> torch.Tensor:
        """The whole of predict_action after the noise draw: a pure function of tensors (what
        the fast path captures in a CUDA graph or compiles)."""
        cond = self.encode({"point_cloud": point_cloud, "agent_pos": agent_pos})
        action = self.normalizer.unnormalize("action", self.sample(cond, noise.to(cond.dtype)))
        start = self.shapes.n_obs_steps - 1
        return action[:, start : start + self.shapes.n_action_steps]

    def enable_fast_inference(
        self,
        batch: int = 1,
        device: str | torch.device | None = None,
        cuda_graph: bool = False,
        compile: bool = False,
        obs_example: Batch | None = None,
    ) -> UnetPolicy:
        """Turn on the fast inference path for calls of batch size `batch`; return self.

        Always: a preallocated noise buffer refilled in place (same numbers as the plain path
        for the same generator). `cuda_graph=True` (CUDA only) captures the whole of
        `_predict_window` (encoder, sampler loop, unnormalisation) into one CUDA graph with static
        input and output tensors, replayed per call. `compile=True` wraps `_predict_window` in
        `torch.compile` (compiled on the first call). Calls of another batch size or
        observation shape fall back to the plain path. Enable after the weights are final
        (loading a state dict in place is fine; moving the module to another device is not:
        call `disable_fast_inference` first). `obs_example` gives the observation shapes for
        the graph capture (default: `shapes.num_points` points).
        """
        device = torch.device(device) if device is not None else self._param_like().device
        if cuda_graph and device.type != "cuda":
            raise ValueError("cuda_graph=True needs a CUDA device")
        self._fast = None
        self._fast = FastPredict(self, batch, device, cuda_graph, compile, obs_example)
        return self

    def disable_fast_inference(self) -> None:
        """Return to the plain inference path (frees the buffers and any captured graph)."""
        self._fast = None

    @property
    def fast_inference(self) -> bool:
        """Return True while the fast inference path is enabled."""
        return self._fast is not None

    @abstractmethod
    def loss(self, action: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """Return (loss, logs) for normalised actions (B, H, Da) under conditions (B, C)."""

    @abstractmethod
    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Return normalised action sequences (B, H, Da) drawn from `noise` under `cond`."""
