"""MP1: a one-step policy trained as a conditional MeanFlow with a CFG-aware target and the
dispersive loss on the U-Net's down-level features (paper's Method section; FACTS.md says
which values come from the released code)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from types import MappingProxyType

import torch
from torch import nn
from torch.func import jvp

from mp1bench.config import INFERENCE_ONLY, check_choice, check_range
from mp1bench.interface import Shapes
from mp1bench.nn.conv import shared_live_weights
from mp1bench.nn.dispersive import SCALES, dispersive_loss
from mp1bench.nn.precision import at_least_fp32, in_fp32
from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig

UFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class MP1Config(UnetPolicyConfig):
    """MP1's hyper-parameters; defaults are the released code's (LogSSim/MP1), which produced
    the paper's numbers. The paper's own forms, where its text differs, are options:
    `cfg_form="learned_null"` (a null condition) and `dispersive_scale="none"` (unscaled).

    `share_r_equals_t` is the fraction of each batch whose interval is empty (r = t: plain flow
    matching samples); the released code calls it `flow_ratio`, and the paper's text calls its
    complement the flow ratio.
    """

    time_scale: float = 1.0  # the released U-Net sees raw t and r in [0, 1]
    # time_combine (UnetPolicyConfig): "sum", the released e(t) + e(r) from two encoders
    share_r_equals_t: float = 0.5
    time_mu: float = -0.4
    time_sigma: float = 1.0
    time_input: str = "t_r"  # the net sees (t, r), or "t_delta": (t, t - r) as MeanFlow upstream
    cfg_scale: float = 2.0  # w; 1 turns guidance off
    cfg_form: str = "released"  # u(z,t,t|c) without grad; "learned_null": the paper's null c
    cond_drop_prob: float = 0.1  # share trained on the null condition ("learned_null" form)
    adaptive_power: float = 0.5  # loss weight 1 / (d + adaptive_eps)^p, stop-gradient
    adaptive_eps: float = 1e-3
    dispersive: bool = True
    dispersive_weight: float = 0.5  # lambda
    dispersive_tau: float = 1.0
    # distances / batch max with its gradient (released) | batch_max_detached | none (paper)
    dispersive_scale: str = "batch_max"
    nfe: int = field(default=1, metadata=INFERENCE_ONLY)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("policy", "share_r_equals_t", self.share_r_equals_t, 0.0, 1.0)
        check_range("policy", "cond_drop_prob", self.cond_drop_prob, 0.0, 1.0)
        check_choice("policy", "time_input", self.time_input, ("t_r", "t_delta"))
        check_choice("policy", "cfg_form", self.cfg_form, ("released", "learned_null"))
        check_choice("policy", "dispersive_scale", self.dispersive_scale, SCALES)
        check_range("policy", "nfe", self.nfe, 1, 1000)


def sample_times(
    b: int, cfg: MP1Config, device: torch.device, dtype: torch.dtype, generator=None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Return (r, t), each (b,): two logit-normal draws, t the larger, r the smaller, and
    floor(share_r_equals_t * b) rows (the released code's `int(...)`) with r set to t."""
    normal = torch.randn((2, b), generator=generator, device=device, dtype=dtype)
    draws = torch.sigmoid(normal * cfg.time_sigma + cfg.time_mu)
    t, r = draws.max(0).values, draws.min(0).values
    n_equal = int(cfg.share_r_equals_t * b)
    order = torch.randperm(b, generator=generator, device=device)
    equal = torch.zeros(b, dtype=torch.bool, device=device)
    equal[order[:n_equal]] = True
    return torch.where(equal, t, r), t


def meanflow_target(
    u_fn: Callable, z: torch.Tensor, r: torch.Tensor, t: torch.Tensor, v: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, object]:
    """Return (u, u_tgt, aux): u = u_fn(z, r, t) with its graph, and the MeanFlow target
    u_tgt = v - (t - r) (v . d_z u + d_t u), detached, from one forward-mode JVP with tangents
    (v, 1, 0) for (z, t, r). `u_fn` returns (u, aux)."""

    def fn(z_: torch.Tensor, t_: torch.Tensor, r_: torch.Tensor):
        return u_fn(z_, r_, t_)

    u, dudt, aux = jvp(fn, (z, t, r), (v, torch.ones_like(t), torch.zeros_like(r)), has_aux=True)
    gap = (t - r).reshape(-1, *([1] * (z.dim() - 1)))
    with in_fp32(u):  # a bf16 net's outputs: the target (and the loss on u) in fp32
        u, dudt = at_least_fp32(u), at_least_fp32(dudt)
        return u, (v - gap * dudt).detach(), aux


def adaptive_loss(u: torch.Tensor, target: torch.Tensor, power: float, eps: float) -> torch.Tensor:
    """Return mean_b of d_b / sg(d_b + eps)^power, d_b the per-sample mean squared error."""
    d = (u - target).pow(2).flatten(1).mean(1)
    return (d / (d.detach() + eps).pow(power)).mean()


class MeanFlow:
    """The MP1 objective and sampler over any net(sample, times (B, 2), cond, return_features).

    With `net_jvp(sample, d_sample, times, d_times, cond) -> (out, d_out)` (the U-Net's
    derivative by hand, mp1bench.nn.tangent) the loss takes the fast path (`_loss_fast`): the
    same math as the reference path (`torch.func.jvp`, kept for nets without `net_jvp` and as
    the tests' reference), at about half the cost of a step."""

    def __init__(
        self,
        cfg: MP1Config,
        net: Callable,
        null_cond: nn.Parameter | None,
        net_jvp: Callable | None = None,
    ) -> None:
        self.cfg = cfg
        self.net = net
        self.null_cond = null_cond
        self.net_jvp = net_jvp

    def times(self, r: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Return the (B, 2) time input the net sees for the interval [r, t]."""
        second = r if self.cfg.time_input == "t_r" else t - r
        return torch.stack([t, second], dim=-1)

    def u(self, z: torch.Tensor, r: torch.Tensor, t: torch.Tensor, cond: torch.Tensor):
        """Return the average velocity u(z, r, t | cond)."""
        return self.net(z, self.times(r, t), cond)

    def loss(
        self,
        x: torch.Tensor,
        cond: torch.Tensor,
        generator=None,
        e: torch.Tensor | None = None,
        r: torch.Tensor | None = None,
        t: torch.Tensor | None = None,
        diagnostics: bool = False,
    ):
        """Return (loss, logs) for clean normalised samples x (B, ...) under cond (B, C); logs
        are detached 0-d tensors (no host synchronisation), with `diagnostics` also the norm of
        the dispersive term's gradient on the features (an extra backward pass).

        The noise `e` and the times `r`, `t` are drawn unless given (tests inject them)."""
        cfg = self.cfg
        b = x.shape[0]
        if e is None:
            e = torch.randn(x.shape, generator=generator, device=x.device, dtype=x.dtype)
        if r is None or t is None:
            r, t = sample_times(b, cfg, x.device, x.dtype, generator)
            n_equal = int(cfg.share_r_equals_t * b)  # the rows sample_times set to r = t
        else:
            n_equal = int((r == t).sum())
        bcast = (-1, *([1] * (x.dim() - 1)))
        z = (1 - t.reshape(bcast)) * x + t.reshape(bcast) * e
        v = e - x
        drop = None
        if cfg.cfg_form == "learned_null":
            drop = torch.rand(b, generator=generator, device=x.device) < cfg.cond_drop_prob
            null = self.null_cond.expand_as(cond)
            cond = torch.where(drop[:, None], null, cond)
        if self.net_jvp is None:
            u, target, features = self._target_reference(z, r, t, v, cond, drop)
        else:
            u, target, features = self._target_fast(z, r, t, v, cond, drop, n_equal)
        return self._total(u, target, features, diagnostics)

    def _guided(self, v: torch.Tensor, u_ref: torch.Tensor, drop: torch.Tensor | None):
        """Return the CFG-aware velocity w v + (1 - w) u_ref (unconditional rows keep v)."""
        v_tilde = self.cfg.cfg_scale * v + (1 - self.cfg.cfg_scale) * u_ref
        if drop is not None:  # learned_null: unconditional samples keep the plain velocity
            v_tilde = torch.where(drop.reshape(-1, *([1] * (v.dim() - 1))), v, v_tilde)
        return v_tilde

    def _target_reference(self, z, r, t, v, cond, drop):
        """Return (u, u_tgt, features) with one `torch.func.jvp` over the whole batch."""
        cfg = self.cfg
        if cfg.cfg_scale != 1.0:
            with torch.no_grad():
                ref = cond if cfg.cfg_form == "released" else self.null_cond.expand_as(cond)
                v = self._guided(v, self.u(z, t, t, ref), drop)

        def u_fn(z_, r_, t_):
            return self.net(z_, self.times(r_, t_), cond, return_features=True)

        return meanflow_target(u_fn, z, r, t, v)

    def _target_fast(self, z, r, t, v, cond, drop, n_equal):
        """Return (u, u_tgt, features) as `_target_reference` does, from one forward under the
        graph and, for the rows with r != t only, the CFG reference pass and the JVP by hand.

        Where r = t the target is v~ itself (its JVP term has the factor t - r = 0), and under
        the released CFG form the reference u(z, t, t | c) is u of that row: both are reused."""
        cfg = self.cfg
        b = z.shape[0]
        u, features = self.net(z, self.times(r, t), cond, return_features=True)
        # rows with r != t first (stable order, no host synchronisation); a tie r = t among
        # them is harmless (its JVP term is 0 either way)
        live = torch.argsort((r == t).to(torch.int8), stable=True)[: b - n_equal]
        with torch.no_grad(), shared_live_weights():
            zl, rl, tl = z[live], r[live], t[live]
            if cfg.cfg_scale != 1.0:
                if cfg.cfg_form == "released":
                    u_ref = u.detach().clone()
                    if n_equal < b:
                        u_ref[live] = self.u(zl, tl, tl, cond[live])
                else:
                    u_ref = self.u(z, t, t, self.null_cond.expand_as(cond))
                v = self._guided(v, u_ref, drop)
            with in_fp32(u):
                target = at_least_fp32(v).clone()
            if n_equal < b:
                d_times = self.times(torch.zeros_like(rl), torch.ones_like(tl))
                _, dudt = self.net_jvp(zl, v[live], self.times(rl, tl), d_times, cond[live])
                with in_fp32(u):
                    gap = (tl - rl).reshape(-1, *([1] * (z.dim() - 1)))
                    target[live] = target[live] - gap * at_least_fp32(dudt)
        return at_least_fp32(u), target, features

    def _total(self, u, target, features, diagnostics: bool):
        """Return (loss, logs): the adaptive MeanFlow loss plus the dispersive term."""
        cfg = self.cfg
        with in_fp32(u):
            mf = adaptive_loss(u, target, cfg.adaptive_power, cfg.adaptive_eps)
        logs = {"loss_meanflow": mf.detach(), "mse": (u - target).detach().pow(2).mean()}
        total = mf
        if cfg.dispersive and cfg.dispersive_weight and features:
            disp = sum(
                dispersive_loss(f, cfg.dispersive_tau, cfg.dispersive_scale) for f in features
            )
            term = cfg.dispersive_weight * disp
            if diagnostics:  # one more backward pass through the U-Net: only when asked
                grads = torch.autograd.grad(term, features, retain_graph=True, allow_unused=True)
                norm = torch.sqrt(sum(g.pow(2).sum() for g in grads if g is not None))
                logs["dispersive_grad_norm"] = norm.detach()
            logs["loss_dispersive"] = disp.detach()
            total = total + term
        logs["loss"] = total.detach()
        return total, logs

    def sample(self, cond: torch.Tensor, noise: torch.Tensor, nfe: int) -> torch.Tensor:
        """Return samples from noise at t=1 in `nfe` steps: z_r = z_t - (t - r) u(z_t, r, t)."""
        z = noise
        b = noise.shape[0]
        bcast = (-1, *([1] * (noise.dim() - 1)))
        for k in range(nfe):
            t = torch.full((b,), 1.0 - k / nfe, device=z.device, dtype=z.dtype)
            r = torch.full((b,), 1.0 - (k + 1) / nfe, device=z.device, dtype=z.dtype)
            z = z - (t - r).reshape(bcast) * self.u(z, r, t, cond)
        return z


class MP1Policy(UnetPolicy):
    """MP1 on the shared encoder and U-Net: MeanFlow training, one network evaluation to act."""

    name = "mp1"
    config_class = MP1Config
    version = 2  # 2: released time path (raw t, r; two encoders summed), dispersive max gradient
    train_defaults = MappingProxyType({"pad_after": 3})  # the release's n_action_steps: 4
    n_times = 2

    def __init__(self, config: MP1Config, shapes: Shapes) -> None:
        super().__init__(config, shapes)
        self.null_cond = (
            nn.Parameter(torch.zeros(1, self.encoder.out_dim))
            if config.cfg_form == "learned_null"
            else None
        )
        self.meanflow = MeanFlow(config, self.net, self.null_cond, self.net_jvp)

    @property
    def nfe(self) -> int:
        return self.config.nfe

    def loss(self, action: torch.Tensor, cond: torch.Tensor):
        return self.meanflow.loss(action, cond, diagnostics=self.diagnostics)

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        return self.meanflow.sample(cond, noise, self.config.nfe)
