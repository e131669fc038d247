"""FlowPolicy: consistency flow matching over action sequences, sampled with one Euler step.

The defaults are the released code's (zql-kk/FlowPolicy, `policy/flowpolicy.py`): t = 1 is
data and t = 0 noise; t ~ U[eps, 1], r = min(t + delta, 1); the loss compares the segment-end
estimates f_t and f_r of both branches, with gradients through both, plus alpha times a
velocity term masked to (t < 1) and (segment_end - t > 1.01 delta) and averaged over every
element; the net sees 99 t; sampling takes N Euler steps of dt = 1/N from t = eps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import torch

from mp1bench.config import INFERENCE_ONLY, check_range
from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig


@dataclass(frozen=True)
class FlowPolicyConfig(UnetPolicyConfig):
    """FlowPolicy's hyper-parameters; defaults are the released code's."""

    time_scale: float = 99.0  # the release feeds the U-Net 99 t
    num_segments: int = 2
    eps: float = 1e-2  # t ~ U[eps, 1]; sampling starts at t = eps
    delta: float = 1e-2  # r = min(t + delta, 1)
    alpha: float = 1e-5  # weight of the velocity-consistency term
    boundary: float = 1.0  # f_r is the exact segment end where r >= boundary (release: 1)
    r_branch_grad: bool = True  # False: the r branch is a stop-gradient target (not the release)
    nfe: int = field(default=1, metadata=INFERENCE_ONLY)  # Euler steps of 1/nfe from t = eps

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("policy", "num_segments", self.num_segments, 1, 1000)
        check_range("policy", "eps", self.eps, 0.0, 1.0)
        check_range("policy", "delta", self.delta, 0.0, 1.0)
        check_range("policy", "alpha", self.alpha, 0.0, float("inf"))
        check_range("policy", "boundary", self.boundary, 0.0, 1.0)
        check_range("policy", "nfe", self.nfe, 1, 1000)


class FlowPolicyPolicy(UnetPolicy):
    """FlowPolicy on the shared encoder and U-Net."""

    name = "flowpolicy"
    config_class = FlowPolicyConfig
    version = 2  # 2: the released loss (both branches' gradients, masked v term), 99 t, eps start
    train_defaults = MappingProxyType({"pad_after": 3})  # the release's n_action_steps: 4

    @property
    def nfe(self) -> int:
        return self.config.nfe

    def segment_end(self, t: torch.Tensor) -> torch.Tensor:
        """Return the right end of the segment of [0, 1] that holds each t (B,)."""
        k = self.config.num_segments
        edges = torch.linspace(0.0, 1.0, k + 1, device=t.device, dtype=t.dtype)
        return edges[torch.searchsorted(edges, t.contiguous(), side="left").clamp(1, k)]

    def loss(
        self,
        action: torch.Tensor,
        cond: torch.Tensor,
        x0: torch.Tensor | None = None,
        t: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """Return (loss, logs); `x0` (noise) and `t` are drawn unless given (tests inject them)."""
        cfg = self.config
        b = action.shape[0]
        bcast = (-1, *([1] * (action.dim() - 1)))
        if x0 is None:
            x0 = torch.randn_like(action)
        if t is None:
            t = cfg.eps + (1.0 - cfg.eps) * torch.rand(b, device=action.device, dtype=action.dtype)
        r = (t + cfg.delta).clamp(max=1.0)
        end = self.segment_end(t)
        tb, rb, eb = t.reshape(bcast), r.reshape(bcast), end.reshape(bcast)
        x_t = tb * action + (1 - tb) * x0
        x_r = rb * action + (1 - rb) * x0
        x_end = eb * action + (1 - eb) * x0
        v_t = self.net(x_t, t, cond)
        with torch.set_grad_enabled(cfg.r_branch_grad and torch.is_grad_enabled()):
            v_r = self.net(x_r, r, cond)
        f_t = x_t + (eb - tb) * v_t
        f_r = torch.where(rb < cfg.boundary, x_r + (eb - rb) * v_r, x_end)
        loss_f = (f_t - f_r).pow(2).flatten(1).mean(1)
        keep = (t < cfg.boundary) & (end - t > 1.01 * cfg.delta)
        loss_v = ((v_t - v_r).pow(2) * keep.reshape(bcast)).flatten(1).mean(1)
        loss = (loss_f + cfg.alpha * loss_v).mean()
        logs = {"loss": loss, "loss_f": loss_f.mean(), "loss_v": loss_v.mean()}
        return loss, {k: v.detach() for k, v in logs.items()}

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        x = noise
        n = cfg.nfe
        ones = torch.ones(x.shape[0], device=x.device, dtype=x.dtype)
        for k in range(n):
            x = x + self.net(x, ones * (k / n * (1 - cfg.eps) + cfg.eps), cond) / n
        return x
