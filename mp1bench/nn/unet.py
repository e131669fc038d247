"""The conditional 1-D temporal U-Net of Diffusion Policy / DP3, with k scalar time inputs and
taps on the outputs of its down levels (the features the dispersive loss acts on)."""

from __future__ import annotations

import math

import torch
from torch import nn

from mp1bench.nn.conv import TapConv1d


class SinusoidalEmbedding(nn.Module):
    """Sinusoidal embedding of a scalar time (B,) -> (B, dim)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freqs = torch.exp(
            torch.arange(half, device=t.device, dtype=t.dtype) * (-math.log(10000.0) / (half - 1))
        )
        angles = t[:, None] * freqs[None, :]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    """Conv1d ('same' padding; as a matmul over the live taps at short lengths) -> GroupNorm
    -> Mish."""

    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int) -> None:
        super().__init__(
            TapConv1d(c_in, c_out, kernel),
            nn.GroupNorm(groups, c_out),
            nn.Mish(),
        )


class ResidualBlock(nn.Module):
    """Two conv blocks with FiLM (per-channel scale and bias from the condition) between them."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int) -> None:
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel, groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(cond).unsqueeze(-1).chunk(2, dim=1)
        out = self.block1(x) * scale + bias
        return self.block2(out) + self.skip(x)


def time_encoder(dim: int) -> nn.Sequential:
    """Return DP3's time encoder without its sinusoid: Linear(dim, 4 dim) -> Mish -> Linear."""
    return nn.Sequential(nn.Linear(dim, 4 * dim), nn.Mish(), nn.Linear(4 * dim, dim))


TIME_COMBINES = ("sum", "concat")
"""How k > 1 times enter the condition: `sum`: each time has its own sinusoid + MLP encoder
and the encodings are summed (MP1's release, as MeanFlow upstream); `concat`: the k sinusoids
are concatenated and go through one MLP. With k = 1 both are DP3's single encoder."""


class ConditionalUnet1D(nn.Module):
    """U-Net over the time axis of an action sequence, conditioned on k times and a vector.

    `forward(sample (B, H, Da), times (B, k), cond (B, C), return_features=False)` returns the
    output (B, H, Da), and with `return_features` also the list of down-level outputs taken
    before each downsample (one tensor (B, C_l, H_l) per level that is followed by one).
    """

    def __init__(
        self,
        input_dim: int,
        cond_dim: int,
        n_times: int = 1,
        time_embed_dim: int = 128,
        down_dims: tuple[int, ...] = (512, 1024, 2048),
        kernel_size: int = 5,
        n_groups: int = 8,
        blocks_per_level: int = 2,
        mid_blocks: int = 2,
        time_combine: str = "sum",
    ) -> None:
        super().__init__()
        if time_combine not in TIME_COMBINES:
            raise ValueError(f"time_combine must be one of {TIME_COMBINES}, got {time_combine!r}")
        self.n_times = n_times
        self.time_combine = "concat" if n_times == 1 else time_combine
        self.time_embed = SinusoidalEmbedding(time_embed_dim)
        if self.time_combine == "concat":
            self.time_mlp = nn.Sequential(
                nn.Linear(n_times * time_embed_dim, 4 * time_embed_dim),
                nn.Mish(),
                nn.Linear(4 * time_embed_dim, time_embed_dim),
            )
        else:
            self.time_mlps = nn.ModuleList(time_encoder(time_embed_dim) for _ in range(n_times))
        film_dim = time_embed_dim + cond_dim
        dims = [input_dim, *down_dims]
        levels = list(zip(dims[:-1], dims[1:]))

        def res(c_in: int, c_out: int) -> ResidualBlock:
            return ResidualBlock(c_in, c_out, film_dim, kernel_size, n_groups)

        self.down = nn.ModuleList()
        for i, (c_in, c_out) in enumerate(levels):
            blocks = nn.ModuleList(
                [res(c_in, c_out)] + [res(c_out, c_out) for _ in range(blocks_per_level - 1)]
            )
            last = i == len(levels) - 1
            sample = nn.Identity() if last else nn.Conv1d(c_out, c_out, 3, stride=2, padding=1)
            self.down.append(nn.ModuleList([blocks, sample]))
        self.n_taps = len(levels) - 1
        self.mid = nn.ModuleList([res(dims[-1], dims[-1]) for _ in range(mid_blocks)])
        self.up = nn.ModuleList()
        for c_in, c_out in reversed(levels[1:]):
            blocks = nn.ModuleList(
                [res(2 * c_out, c_in)] + [res(c_in, c_in) for _ in range(blocks_per_level - 1)]
            )
            sample = nn.ConvTranspose1d(c_in, c_in, 4, stride=2, padding=1)
            self.up.append(nn.ModuleList([blocks, sample]))
        self.final = nn.Sequential(
            Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
            nn.Conv1d(down_dims[0], input_dim, 1),
        )

    def encode_times(self, times: torch.Tensor) -> torch.Tensor:
        """Return the time part (B, time_embed_dim) of the FiLM condition for times (B, k)."""
        if self.time_combine == "concat":
            b = times.shape[0]
            return self.time_mlp(self.time_embed(times.reshape(-1)).reshape(b, -1))
        return sum(mlp(self.time_embed(times[:, i])) for i, mlp in enumerate(self.time_mlps))

    def forward(
        self,
        sample: torch.Tensor,
        times: torch.Tensor,
        cond: torch.Tensor,
        return_features: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, list[torch.Tensor]]:
        if times.dim() == 1:
            times = times[:, None]
        film = torch.cat([self.encode_times(times), cond], dim=-1)
        x = sample.transpose(1, 2)
        skips: list[torch.Tensor] = []
        features: list[torch.Tensor] = []
        for i, (blocks, downsample) in enumerate(self.down):
            for block in blocks:
                x = block(x, film)
            skips.append(x)
            if i < self.n_taps:
                features.append(x)
            x = downsample(x)
        for block in self.mid:
            x = block(x, film)
        for blocks, upsample in self.up:
            x = torch.cat([x, skips.pop()], dim=1)
            for block in blocks:
                x = block(x, film)
            x = upsample(x)
        # in the input's dtype: under autocast (train.precision=bf16) the net computes in
        # bfloat16 while what the losses see stays fp32 (a no-op at fp32)
        out = self.final(x).transpose(1, 2).to(sample.dtype)
        features = [f.to(sample.dtype) for f in features]
        return (out, features) if return_features else out
