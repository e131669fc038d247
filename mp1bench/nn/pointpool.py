"""The point encoder's per-point MLP and max-pool with a backward pass over the points the
pool picked only.

The max over a cloud's N points sends each channel's gradient to one point (its argmax), so
the points that are no channel's argmax (about 40% of them in trained and untrained encoders
alike) get a zero gradient through every layer below: they add nothing to any weight's
gradient. `pooled_mlp` computes the forward exactly as the layers do (the same kernels, so the
same values) and the backward over the picked points alone: the same sums without their zero
terms, so the same gradients to rounding, at about 60% of the backward's matmuls and
normalisations.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn


def pooled_structure(layers: list[nn.Module]) -> bool:
    """Return whether `layers` are (Linear, LayerNorm over the last dim, ReLU) blocks ending
    in a (Linear, LayerNorm) whose output is max-pooled: the shape `pooled_mlp` computes."""
    if len(layers) < 2 or (len(layers) - 2) % 3:
        return False
    blocks = (len(layers) - 2) // 3
    kinds = [nn.Linear, nn.LayerNorm, nn.ReLU] * blocks + [nn.Linear, nn.LayerNorm]
    return all(type(m) is k for m, k in zip(layers, kinds)) and all(
        m.elementwise_affine and len(m.normalized_shape) == 1
        for m in layers
        if isinstance(m, nn.LayerNorm)
    )


class _PooledMLP(torch.autograd.Function):
    """max over dim -2 of MLP(points), the backward over the argmax rows only."""

    @staticmethod
    def forward(ctx: Any, points: torch.Tensor, eps: tuple[float, ...], *params: torch.Tensor):
        x = points.reshape(-1, points.shape[-2], points.shape[-1])  # (clouds, N, 3)
        saved: list[torch.Tensor] = []
        n_blocks = len(eps)
        for i in range(n_blocks):
            w, b, gamma, beta = params[4 * i : 4 * i + 4]
            z = F.linear(x, w, b)
            y, mean, rstd = torch.native_layer_norm(z, (z.shape[-1],), gamma, beta, eps[i])
            saved += [x, z, mean, rstd]
            x = F.relu(y) if i < n_blocks - 1 else y
        values, idx = x.max(dim=-2)
        ctx.save_for_backward(idx, *saved, *params)
        ctx.n_blocks, ctx.shape = n_blocks, points.shape
        return values.reshape(*points.shape[:-2], values.shape[-1])

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor):
        idx, *rest = ctx.saved_tensors
        n = ctx.n_blocks
        saved, params = rest[: 4 * n], rest[4 * n :]
        clouds, points = idx.shape[0], ctx.shape[-2]
        g = grad.reshape(clouds, -1)
        flat = (torch.arange(clouds, device=idx.device)[:, None] * points + idx).reshape(-1)
        rows = torch.unique(flat)  # the picked points, sorted
        where = torch.searchsorted(rows, flat)
        channels = torch.arange(g.shape[1], device=g.device).repeat(clouds)
        gy = g.new_zeros(len(rows), g.shape[1]).index_put_(
            (where, channels), g.reshape(-1), accumulate=True
        )
        grads: list[torch.Tensor | None] = [None] * len(params)
        following = gy  # the input of the block after block i (set before it is read)
        for i in reversed(range(n)):
            block = saved[4 * i : 4 * i + 4]
            x, z, mean, rstd = (t.reshape(clouds * points, -1)[rows] for t in block)
            w, _b, gamma, beta = params[4 * i : 4 * i + 4]
            if i < n - 1:  # through this block's ReLU: its output is the next block's input
                gy = torch.ops.aten.threshold_backward(gy, following, 0.0)
            gz, grads[4 * i + 2], grads[4 * i + 3] = torch.ops.aten.native_layer_norm_backward(
                gy, z, [z.shape[-1]], mean, rstd, gamma, beta, [True, True, True]
            )
            grads[4 * i] = gz.t() @ x
            grads[4 * i + 1] = gz.sum(0)
            if i > 0:
                gy, following = gz @ w, x
        return (None, None, *grads)


def pooled_mlp(layers: list[nn.Module], points: torch.Tensor) -> torch.Tensor:
    """Return max over dim -2 of the MLP `layers` (pooled_structure) applied to points
    (..., N, 3), as the layers and a max-pool give it; under autograd the backward runs over
    the picked points only. Falls back to the layers themselves where it would not apply
    (no autograd, autocast, points that need their own gradient, a device other than CPU or
    CUDA)."""
    kind = points.device.type
    fast = (
        kind in ("cpu", "cuda")  # others (meta: shape checks) take the layers themselves
        and torch.is_grad_enabled()
        and not points.requires_grad
        and not torch.is_autocast_enabled(kind)
        and any(p.requires_grad for m in layers for p in m.parameters())
    )
    if not fast:
        h = points
        for layer in layers:
            h = layer(h)
        return h.max(dim=-2).values
    lin, norms = layers[0::3], layers[1::3]
    params = [t for a, b in zip(lin, norms) for t in (a.weight, a.bias, b.weight, b.bias)]
    eps = tuple(float(m.eps) for m in norms)
    return _PooledMLP.apply(points, eps, *params)
