"""Dispersive loss (InfoNCE with squared l2 distances and no positive pairs) on features."""

from __future__ import annotations

import math

import torch


def dispersive_loss(
    features: torch.Tensor, tau: float = 1.0, scale: str = "batch_max"
) -> torch.Tensor:
    """Return log mean_ij exp(-||z_i - z_j||^2 / tau) over all B^2 pairs of a batch (B, ...).

    Features are flattened per sample. `scale="batch_max"` divides the distances by the batch
    maximum (held constant in the gradient), as MP1's released code does; `scale="none"` is the
    paper's form, which underflows to -log B on wide features. Finite when all features are equal.
    """
    z = features.flatten(1)
    b = z.shape[0]
    sq = (z * z).sum(1)
    dist = (sq[:, None] + sq[None, :] - 2.0 * z @ z.T).clamp_min(0.0)
    dist = dist * (1.0 - torch.eye(b, device=z.device, dtype=z.dtype))  # exact zero diagonal
    if scale == "batch_max":
        dist = dist / dist.detach().max().clamp_min(1e-12)
    elif scale != "none":
        raise ValueError(f"unknown dispersive scale {scale!r}")
    return torch.logsumexp((-dist / tau).flatten(), dim=0) - math.log(b * b)
