"""DP3's point-cloud encoder and state MLP, and the observation encoder that joins them."""

from __future__ import annotations

import torch
from torch import nn

from mp1bench.nn.pointpool import pooled_mlp, pooled_structure


class PointEncoder(nn.Module):
    """Per-point MLP 3-64-128-256 (LayerNorm + ReLU), max-pool, Linear 256-out + LayerNorm."""

    def __init__(self, out_dim: int = 64, hidden: tuple[int, ...] = (64, 128, 256)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = 3
        for width in hidden:
            layers += [nn.Linear(prev, width), nn.LayerNorm(width), nn.ReLU()]
            prev = width
        self.mlp = nn.Sequential(*layers)
        self.projection = nn.Sequential(nn.Linear(prev, out_dim), nn.LayerNorm(out_dim))
        self.out_dim = out_dim

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Return (..., out_dim) features of clouds (..., N, 3).

        The max-pool runs before the last ReLU: relu(max_n h) = max_n relu(h) (ReLU is
        monotone), so the ReLU and its backward touch one row per cloud instead of N, and the
        pool's backward scatters into its argmax instead of masking every point (the same
        weight gradients: points that tie have the same features and the same Jacobian)."""
        layers = list(self.mlp)
        last = layers.pop() if layers and isinstance(layers[-1], nn.ReLU) else nn.Identity()
        if pooled_structure(layers):  # the backward over the pool's picked points only
            return self.projection(last(pooled_mlp(layers, points)))
        h = points
        for layer in layers:
            h = layer(h)
        return self.projection(last(h.max(dim=-2).values))


class StateMLP(nn.Module):
    """Robot-state MLP Ds-64-64 (ReLU between layers, none after the last)."""

    def __init__(self, in_dim: int, sizes: tuple[int, ...] = (64, 64)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = in_dim
        for i, width in enumerate(sizes):
            layers.append(nn.Linear(prev, width))
            if i < len(sizes) - 1:
                layers.append(nn.ReLU())
            prev = width
        self.mlp = nn.Sequential(*layers)
        self.out_dim = prev

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        """Return (..., out_dim) features of states (..., Ds)."""
        return self.mlp(state)


class ObsEncoder(nn.Module):
    """Encodes an observation window into one condition vector c = (f_v, f_s) per sample."""

    def __init__(
        self,
        agent_pos_dim: int,
        n_obs_steps: int,
        point_dim: int = 64,
        state_sizes: tuple[int, ...] = (64, 64),
    ) -> None:
        super().__init__()
        self.points = PointEncoder(point_dim)
        self.state = StateMLP(agent_pos_dim, state_sizes)
        self.n_obs_steps = n_obs_steps
        self.out_dim = n_obs_steps * (point_dim + self.state.out_dim)

    def forward(self, point_cloud: torch.Tensor, agent_pos: torch.Tensor) -> torch.Tensor:
        """Return (B, out_dim) from point_cloud (B, To, N, 3) and agent_pos (B, To, Ds)."""
        feats = torch.cat([self.points(point_cloud), self.state(agent_pos)], dim=-1)
        return feats.flatten(1)
