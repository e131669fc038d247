"""MP1's objective learns a conditional bimodal distribution that one network step samples.

The task: two conditions, each a 2-D target made of two tight modes (std 0.02, modes 0.7 to
0.9 apart). A MeanFlow net trained on it must, with one network evaluation, put at least 90%
of the samples within 0.1 of a mode of their own condition and at least 30% near each mode;
the same net trained with every sample at r = t (plain flow matching) lands near the
condition's mean at one step, so it must put at most half as many near a mode.

The first test's MP1Config departs from the policy's defaults in three fields, so that a small
MLP learns the one-step map on two CPU cores in about 15 s; the flow-matching comparison uses
the same ones (the second test holds the defaults to a lower, measured bar):
- `dispersive=False`: the dispersive term spreads the hidden features of this MLP, which has
  no U-Net down-levels to regularise, and slows learning (about 84% near a mode with it);
- `time_mu=0, time_sigma=1.5` instead of (-0.4, 1.0): a wider logit-normal reaches the long
  intervals (r near 0, t near 1) that one-step sampling uses (about 88% with the defaults);
- `adaptive_power=0.75` instead of 0.5 (0.5: about 93%, too close to the 90% bound).
CFG keeps its default scale 2 (scale 1 gives much the same). The net multiplies z by 8 before
its first layer, so it can form the sharp boundary between the two modes quickly.
"""

import torch
from torch import nn

from mp1bench.policies.mp1 import MeanFlow, MP1Config

MODES = torch.tensor([[[-0.35, 0.4], [0.35, 0.4]], [[-0.3, -0.35], [0.3, 0.35]]])  # (cond, mode, 2)
DATA_STD = 0.02
SETTINGS = dict(dispersive=False, time_mu=0.0, time_sigma=1.5, adaptive_power=0.75)


class TinyNet(nn.Module):
    """An MLP with the U-Net's signature: net(z, times, cond, return_features)."""

    def __init__(self, width: int = 128, z_gain: float = 8.0) -> None:
        super().__init__()
        self.z_gain = z_gain
        self.freqs = torch.tensor([0.5, 1.0, 2.0])
        d_in = 2 + 2 * 2 * len(self.freqs) + 2 + 2  # z, sin/cos of both times, raw times, cond
        self.body = nn.Sequential(
            nn.Linear(d_in, width), nn.SiLU(),
            nn.Linear(width, width), nn.SiLU(),
            nn.Linear(width, width), nn.SiLU(),
        )  # fmt: skip
        self.out = nn.Linear(width, 2)

    def forward(self, z, times, cond, return_features=False):
        angles = (times[..., None] * self.freqs * torch.pi).flatten(1)
        h = self.body(torch.cat([self.z_gain * z, angles.sin(), angles.cos(), times, cond], -1))
        out = self.out(h)
        return (out, [h]) if return_features else out


def data(b, gen):
    c = torch.randint(0, 2, (b,), generator=gen)
    m = torch.randint(0, 2, (b,), generator=gen)
    x = MODES[c, m] + DATA_STD * torch.randn(b, 2, generator=gen)
    return x, nn.functional.one_hot(c, 2).float(), c


def train(
    share_r_equals_t: float, steps: int = 2000, seed: int = 0, settings: dict | None = None
) -> MeanFlow:
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    net = TinyNet()
    cfg = MP1Config(
        share_r_equals_t=share_r_equals_t, **(SETTINGS if settings is None else settings)
    )
    mf = MeanFlow(cfg, net, None)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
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
    """Return (share of one-step samples within 0.1 of a mode of their condition, per mode)."""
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
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny matmuls: one thread is faster, and results repeat
    try:
        frac, shares = near_modes(train(share_r_equals_t=0.5))
        fm_frac, _ = near_modes(train(share_r_equals_t=1.0))
    finally:
        torch.set_num_threads(threads)
    assert frac >= 0.9, (frac, shares)
    assert min(shares) >= 0.3, shares
    assert fm_frac <= frac / 2, (fm_frac, frac)


# MP1's own defaults (released forms: dispersive term with the max's gradient on the MLP's
# hidden features, logit-normal(-0.4, 1) times, adaptive power 0.5), 2000 steps, measured:
#   seed 0: 69.5% near a mode (shares 0.39 / 0.31); flow matching 1.4%
#   seed 1: 56.7% (0.31 / 0.25); flow matching 2.3%
#   seed 2: 48.0% (0.28 / 0.20); flow matching 1.7%
# Learning is slower than with the settings above, but one step already samples both modes of
# each condition; the bar sits under the lowest measured seed.
def test_defaults_sample_both_modes_in_one_step():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        results = [near_modes(train(0.5, seed=seed, settings={})) for seed in (0, 1)]
    finally:
        torch.set_num_threads(threads)
    for frac, shares in results:
        assert frac >= 0.4, (frac, shares)
        assert min(shares) >= 0.15, shares
