"""Dispersive loss (InfoNCE with squared l2 distances and no positive pairs) on features."""

from __future__ import annotations

import math

import torch

from mp1bench.nn.precision import at_least_fp32, in_fp32

SCALES = ("batch_max", "batch_max_detached", "none")
"""How distances are scaled before the exponential:
- `batch_max`: divided by the batch's largest distance, whose gradient is kept (MP1's release);
- `batch_max_detached`: the same value, the maximum held constant in the gradient;
- `none`: unscaled, the paper's formula (underflows to -log B on wide features)."""


def dispersive_loss(
    features: torch.Tensor, tau: float = 1.0, scale: str = "batch_max"
) -> torch.Tensor:
    """Return log mean_ij exp(-D_ij / tau) over all B^2 pairs of a batch (B, ...), D_ij the
    squared l2 distance of the flattened features, scaled as `scale` says (see SCALES).

    Finite when all features are equal (the maximum is clamped away from zero); computed in
    fp32 even under autocast.
    """
    with in_fp32(features):
        return _dispersive(at_least_fp32(features.flatten(1)), tau, scale)


def _dispersive(z: torch.Tensor, tau: float, scale: str) -> torch.Tensor:
    b = z.shape[0]
    sq = (z * z).sum(1)
    dist = (sq[:, None] + sq[None, :] - 2.0 * z @ z.T).clamp_min(0.0)
    dist = dist * (1.0 - torch.eye(b, device=z.device, dtype=z.dtype))  # exact zero diagonal
    if scale == "batch_max":
        dist = dist / dist.max().clamp_min(1e-12)
    elif scale == "batch_max_detached":
        dist = dist / dist.detach().max().clamp_min(1e-12)
    elif scale != "none":
        raise ValueError(f"unknown dispersive scale {scale!r}; known: {', '.join(SCALES)}")
    return torch.logsumexp((-dist / tau).flatten(), dim=0) - math.log(b * b)
