"""The U-Net's forward-mode derivative written out layer by layer (MP1's du/dt).

`unet_jvp(unet, sample, d_sample, times, d_times, cond)` returns (out, d_out): the U-Net's
output and its directional derivative along (d_sample, d_times), the condition held fixed,
as `torch.func.jvp` gives them (the reference; tests hold the two together in float64). It
builds no autograd graph and runs each linear layer once on the primal and the tangent
stacked along the batch (the tangent without the bias), so it costs about two no-grad
forwards where `torch.func.jvp` under autograd costs about 4.6 forwards.

Every module type in the U-Net needs a rule in RULES: `tangent(module, x, dx)` refuses one
without, and a test fails when a layer type enters the U-Net without its rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn

from mp1bench.nn.conv import TapConv1d
from mp1bench.nn.precision import at_least_fp32
from mp1bench.nn.unet import ConditionalUnet1D, Conv1dBlock, ResidualBlock, SinusoidalEmbedding

Pair = tuple[torch.Tensor, torch.Tensor]


def _stacked(
    op: Callable[[torch.Tensor], torch.Tensor],
    x: torch.Tensor,
    dx: torch.Tensor,
    bias: torch.Tensor | None,
    channel_dim: int,
) -> Pair:
    """Return (op(x) + bias, op(dx)) for a linear map `op` (no bias) in one call."""
    out, d_out = op(torch.cat([x, dx])).chunk(2)
    if bias is not None:
        shape = [1] * out.dim()
        shape[channel_dim] = -1
        out = out + bias.reshape(shape)
    return out, d_out


def _conv(m: nn.Conv1d, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    if isinstance(m, TapConv1d):
        return _stacked(lambda v: m.conv(v, bias=False), x, dx, m.bias, 1)
    return _stacked(lambda v: m._conv_forward(v, m.weight, None), x, dx, m.bias, 1)


def _conv_transpose(m: nn.ConvTranspose1d, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    def op(v: torch.Tensor) -> torch.Tensor:
        return F.conv_transpose1d(
            v, m.weight, None, m.stride, m.padding, m.output_padding, m.groups, m.dilation
        )

    return _stacked(op, x, dx, m.bias, 1)


def _linear(m: nn.Linear, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    return _stacked(lambda v: F.linear(v, m.weight), x, dx, m.bias, -1)


def _group_norm(m: nn.GroupNorm, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    """y = w (x - mean) / s + b over each group; dy = w (dx - mean(dx) - xh mean(xh dx)) / s
    (statistics in fp32 for a half-precision input, as F.group_norm under autocast)."""
    dtype = x.dtype
    x, dx = at_least_fp32(x), at_least_fp32(dx)
    b, c = x.shape[:2]
    xs, dxs = x.reshape(b, m.num_groups, -1), dx.reshape(b, m.num_groups, -1)
    var, mean = torch.var_mean(xs, dim=-1, correction=0, keepdim=True)
    rstd = (var + m.eps).rsqrt()
    xh = (xs - mean) * rstd
    dxh = (dxs - dxs.mean(-1, keepdim=True) - xh * (xh * dxs).mean(-1, keepdim=True)) * rstd
    shape = (1, c) + (1,) * (x.dim() - 2)
    out, d_out = xh.reshape(x.shape), dxh.reshape(x.shape)
    if m.affine:
        out = out * m.weight.reshape(shape) + m.bias.reshape(shape)
        d_out = d_out * m.weight.reshape(shape)
    return out.to(dtype), d_out.to(dtype)


def _mish(_: nn.Mish, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    """mish(x) = x tanh(softplus(x)); mish'(x) = tanh(sp) + x sigmoid(x) (1 - tanh(sp)^2)."""
    tsp = torch.tanh(F.softplus(x))
    return x * tsp, dx * (tsp + x * torch.sigmoid(x) * (1 - tsp * tsp))


def _identity(_: nn.Identity, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    return x, dx


def _sequential(m: nn.Sequential, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    for layer in m:
        x, dx = tangent(layer, x, dx)
    return x, dx


def _sinusoid(m: SinusoidalEmbedding, t: torch.Tensor, dt: torch.Tensor) -> Pair:
    half = m.dim // 2
    freqs = torch.exp(
        torch.arange(half, device=t.device, dtype=t.dtype) * (-math.log(10000.0) / (half - 1))
    )
    angles = t[:, None] * freqs[None, :]
    d_angles = dt[:, None] * freqs[None, :]
    sin, cos = angles.sin(), angles.cos()
    return torch.cat([sin, cos], dim=-1), torch.cat([cos * d_angles, -sin * d_angles], dim=-1)


def residual_block(m: ResidualBlock, x: torch.Tensor, dx: torch.Tensor, film: Pair) -> Pair:
    """ResidualBlock.forward and its tangent: FiLM's product rule on block1's output."""
    (h, dh), (f, df) = tangent(m.block1, x, dx), tangent(m.film, *film)
    scale, bias = f.unsqueeze(-1).chunk(2, dim=1)
    d_scale, d_bias = df.unsqueeze(-1).chunk(2, dim=1)
    out, d_out = h * scale + bias, dh * scale + h * d_scale + d_bias
    (y, dy), (s, ds) = tangent(m.block2, out, d_out), tangent(m.skip, x, dx)
    return y + s, dy + ds


def encode_times(unet: ConditionalUnet1D, times: torch.Tensor, d_times: torch.Tensor) -> Pair:
    """ConditionalUnet1D.encode_times and its tangent."""
    if unet.time_combine == "concat":
        b = times.shape[0]
        e, de = _sinusoid(unet.time_embed, times.reshape(-1), d_times.reshape(-1))
        return tangent(unet.time_mlp, e.reshape(b, -1), de.reshape(b, -1))
    pairs = [
        tangent(mlp, *_sinusoid(unet.time_embed, times[:, i], d_times[:, i]))
        for i, mlp in enumerate(unet.time_mlps)
    ]
    return sum(p[0] for p in pairs), sum(p[1] for p in pairs)  # type: ignore[return-value]


@torch.no_grad()
def unet_jvp(
    unet: ConditionalUnet1D,
    sample: torch.Tensor,
    d_sample: torch.Tensor,
    times: torch.Tensor,
    d_times: torch.Tensor,
    cond: torch.Tensor,
) -> Pair:
    """Return (unet(sample, times, cond), its derivative along (d_sample, d_times)), the
    condition fixed; sample (B, H, Da), times (B, k) or (B,). No autograd graph is built."""
    if times.dim() == 1:
        times, d_times = times[:, None], d_times[:, None]
    e, de = encode_times(unet, times, d_times)
    film = (torch.cat([e, cond], dim=-1), torch.cat([de, torch.zeros_like(cond)], dim=-1))
    x, dx = sample.transpose(1, 2), d_sample.transpose(1, 2)
    skips: list[Pair] = []
    for blocks, downsample in unet.down:
        for block in blocks:
            x, dx = residual_block(block, x, dx, film)
        skips.append((x, dx))
        x, dx = tangent(downsample, x, dx)
    for block in unet.mid:
        x, dx = residual_block(block, x, dx, film)
    for blocks, upsample in unet.up:
        s, ds = skips.pop()
        x, dx = torch.cat([x, s], dim=1), torch.cat([dx, ds], dim=1)
        for block in blocks:
            x, dx = residual_block(block, x, dx, film)
        x, dx = tangent(upsample, x, dx)
    out, d_out = tangent(unet.final, x, dx)
    return out.transpose(1, 2).to(sample.dtype), d_out.transpose(1, 2).to(sample.dtype)


RULES: dict[type, Callable[..., Pair]] = {
    nn.Conv1d: _conv,
    TapConv1d: _conv,
    nn.ConvTranspose1d: _conv_transpose,
    nn.Linear: _linear,
    nn.GroupNorm: _group_norm,
    nn.Mish: _mish,
    nn.Identity: _identity,
    nn.Sequential: _sequential,
    Conv1dBlock: _sequential,
    SinusoidalEmbedding: _sinusoid,
    ResidualBlock: residual_block,
    ConditionalUnet1D: unet_jvp,
}
"""The tangent rule of each module type the U-Net holds (exact types: a subclass needs its
own entry, since it may compute something else)."""

CONTAINERS = (nn.ModuleList,)
"""Module types that only hold others and are never called."""


def tangent(module: nn.Module, x: torch.Tensor, dx: torch.Tensor) -> Pair:
    """Return (module(x), its derivative along dx) by the module type's rule in RULES; raises
    TypeError for a type without one."""
    rule = RULES.get(type(module))
    if rule is None:
        raise TypeError(
            f"no tangent rule for {type(module).__name__}: add one to mp1bench.nn.tangent.RULES "
            "(MP1's target needs the derivative of every layer of the U-Net)"
        )
    return rule(module, x, dx)


def missing_rules(module: nn.Module) -> set[str]:
    """Return the names of the module types inside `module` that have no tangent rule."""
    return {
        type(m).__name__
        for m in module.modules()
        if type(m) not in RULES and not isinstance(m, CONTAINERS)
    }
