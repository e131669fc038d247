"""FlowPolicy: consistency flow matching over action sequences, sampled with one Euler step."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from mp1bench.config import INFERENCE_ONLY, check_range
from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig


@dataclass(frozen=True)
class FlowPolicyConfig(UnetPolicyConfig):
    """FlowPolicy's hyper-parameters; defaults are the paper's (t = 1 is data, t = 0 noise)."""

    # The U-Net's sinusoidal embedding spans periods of 1 to 10^4 time units and DP3 feeds it
    # integer steps 0..99; times in [0, 1] unscaled would leave most frequencies flat, so times
    # are scaled to [0, 100] as DP3's steps are (MP1 uses the same scale).
    time_scale: float = 100.0
    num_segments: int = 2
    eps: float = 1e-2  # t ~ U[eps, 1]
    delta: float = 1e-2  # r = min(t + delta, 1)
    alpha: float = 1e-5  # weight of the velocity-consistency term
    nfe: int = field(default=1, metadata=INFERENCE_ONLY)  # equal Euler steps from t=0 to t=1

    def __post_init__(self) -> None:
        check_range("policy", "num_segments", self.num_segments, 1, 1000)
        check_range("policy", "eps", self.eps, 0.0, 1.0)
        check_range("policy", "delta", self.delta, 0.0, 1.0)
        check_range("policy", "alpha", self.alpha, 0.0, float("inf"))
        check_range("policy", "nfe", self.nfe, 1, 1000)


class FlowPolicyPolicy(UnetPolicy):
    """FlowPolicy on the shared encoder and U-Net; the r-branch of the loss is the target."""

    name = "flowpolicy"
    config_class = FlowPolicyConfig

    @property
    def nfe(self) -> int:
        return self.config.nfe

    def segment_end(self, t: torch.Tensor) -> torch.Tensor:
        """Return the right end of the segment of [0, 1] that holds each t (B,)."""
        k = self.config.num_segments
        edges = torch.linspace(0.0, 1.0, k + 1, device=t.device, dtype=t.dtype)
        return edges[torch.searchsorted(edges, t.contiguous(), side="left").clamp(1, k)]

    def loss(self, action: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, dict]:
        cfg = self.config
        b = action.shape[0]
        bcast = (-1, *([1] * (action.dim() - 1)))
        x0 = torch.randn_like(action)
        t = cfg.eps + (1.0 - cfg.eps) * torch.rand(b, device=action.device, dtype=action.dtype)
        r = (t + cfg.delta).clamp(max=1.0)
        end = self.segment_end(t).reshape(bcast)
        tb, rb = t.reshape(bcast), r.reshape(bcast)
        x_t = tb * action + (1 - tb) * x0
        x_r = rb * action + (1 - rb) * x0
        v_t = self.net(x_t, t, cond)
        with torch.no_grad():
            v_r = self.net(x_r, r, cond)
            f_r = x_r + (end - rb) * v_r
        f_t = x_t + (end - tb) * v_t
        loss_f = (f_t - f_r).pow(2).mean()
        loss_v = (v_t - v_r).pow(2).mean()
        loss = loss_f + cfg.alpha * loss_v
        return loss, {"loss": loss.item(), "loss_f": loss_f.item(), "loss_v": loss_v.item()}

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        x = noise
        n = self.config.nfe
        ones = torch.ones(x.shape[0], device=x.device, dtype=x.dtype)
        for k in range(n):
            x = x + self.net(x, ones * (k / n), cond) / n
        return x
