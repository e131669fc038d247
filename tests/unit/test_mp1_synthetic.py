"""MP1's objective learns a conditional bimodal distribution that one network step samples."""

import torch
from torch import nn

from mp1bench.policies.mp1 import MeanFlow, MP1Config

MODES = torch.tensor([[[-0.35, 0.4], [0.35, 0.4]], [[-0.3, -0.35], [0.3, 0.35]]])  # (cond, mode, 2)


class TinyNet(nn.Module):
    """An MLP with the U-Net's signature: net(z, times, cond, return_features)."""

    def __init__(self, width: int = 128) -> None:
        super().__init__()
        self.inp = nn.Sequential(nn.Linear(2 + 2 * 16 + 2, width), nn.SiLU())
        self.body = nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))
        self.out = nn.Sequential(nn.SiLU(), nn.Linear(width, 2))
        self.freqs = torch.linspace(0.1, 6.0, 16)

    def forward(self, z, times, cond, return_features=False):
        emb = (times[..., None] * self.freqs * torch.pi).flatten(1)
        h = self.body(self.inp(torch.cat([z, emb.sin(), cond], dim=-1)))
        out = self.out(h)
        return (out, [h]) if return_features else out


def data(b, gen):
    c = torch.randint(0, 2, (b,), generator=gen)
    m = torch.randint(0, 2, (b,), generator=gen)
    x = MODES[c, m] + 0.02 * torch.randn(b, 2, generator=gen)
    return x, nn.functional.one_hot(c, 2).float(), c


def train(share_r_equals_t: float, steps: int = 1500, seed: int = 0) -> MeanFlow:
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    net = TinyNet()
    mf = MeanFlow(MP1Config(share_r_equals_t=share_r_equals_t), net, None)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    for _ in range(steps):
        x, cond, _ = data(256, gen)
        loss, _ = mf.loss(x, cond, generator=gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return mf


def near_modes(mf: MeanFlow, n: int = 2000):
    gen = torch.Generator().manual_seed(123)
    _, cond, c = data(n, gen)
    with torch.no_grad():
        x = mf.sample(cond, torch.randn(n, 2, generator=gen), nfe=1)
    dist = (x[:, None, :] - MODES[c]).norm(dim=-1)  # (n, 2 modes of its own condition)
    near = dist.min(1).values < 0.1
    which = dist.argmin(1)
    shares = [((which == k) & near).float().mean().item() for k in range(2)]
    return near.float().mean().item(), shares


def test_one_step_samples_hit_modes_and_flow_matching_does_not():
    frac, shares = near_modes(train(share_r_equals_t=0.5))
    assert frac >= 0.9, (frac, shares)
    assert min(shares) >= 0.3, shares
    fm_frac, _ = near_modes(train(share_r_equals_t=1.0))
    assert fm_frac <= frac / 2, (fm_frac, frac)
