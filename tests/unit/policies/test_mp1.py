"""MP1: the MeanFlow target against the exact average velocity between Gaussians, the (r, t)
draws, the sampler's steps, and one-step sampling of a conditional bimodal task."""

import pytest
import torch
from torch import nn
from torch.func import jvp

from mp1bench.policies.mp1 import MeanFlow, MP1Config, meanflow_target, sample_times

# -- the MeanFlow target is a fixed point of the exact average velocity between Gaussians --

MU = torch.tensor([0.7, -1.3, 0.2], dtype=torch.float64)
S0 = torch.tensor([0.5, 1.5, 0.05], dtype=torch.float64)


@pytest.fixture
def float64():
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(old)


def moments(t):
    """Mean and std of z_t = (1 - t) x + t e with x ~ N(MU, S0^2), e ~ N(0, 1)."""
    t = t[:, None]
    return (1 - t) * MU, torch.sqrt((1 - t) ** 2 * S0**2 + t**2)


def velocity(z, t):
    """The closed-form marginal velocity E[e - x | z_t = z] (the flow between Gaussians)."""
    m, s = moments(t)
    ds = (-(1 - t[:, None]) * S0**2 + t[:, None]) / s
    return -MU + ds / s * (z - m)


def average_velocity(z, r, t):
    """The closed-form u(z, r, t) = (z - Phi_{t->r}(z)) / (t - r), equal to v when r = t."""
    mt, st = moments(t)
    mr, sr = moments(r)
    z_r = mr + sr / st * (z - mt)
    gap = (t - r)[:, None]
    same = gap.abs() < 1e-12
    return torch.where(same, velocity(z, t), (z - z_r) / torch.where(same, 1.0, gap))


def draw(n=256, seed=0):
    g = torch.Generator().manual_seed(seed)
    a, b = torch.rand(n, generator=g), torch.rand(n, generator=g)
    t, r = torch.maximum(a, b) * 0.98 + 0.01, torch.minimum(a, b) * 0.98 + 0.01
    r[::4] = t[::4]  # a quarter with r = t
    z = torch.randn(n, 3, generator=g) * 1.5
    return z, r, t


@pytest.mark.usefixtures("float64")
def test_target_is_fixed_point_of_exact_average_velocity():
    z, r, t = draw()
    u, target, _ = meanflow_target(
        lambda z_, r_, t_: (average_velocity(z_, r_, t_), ()), z, r, t, velocity(z, t)
    )
    torch.testing.assert_close(u, average_velocity(z, r, t), rtol=0, atol=1e-12)
    assert (target - u).abs().max() < 1e-6
    assert (r == t).any() and (r < t).any()


def wrong_target(kind, z, r, t, v):
    """Targets with a mistaken tangent order, sign or time convention."""
    fn = average_velocity
    if kind == "tangents_swapped":  # d/dr instead of d/dt
        tangents = (v, torch.zeros_like(t), torch.ones_like(r))
        _, d = jvp(lambda a, b, c: fn(a, c, b), (z, t, r), tangents)
        return v - (t - r)[:, None] * d
    tangents = (v, torch.ones_like(t), torch.zeros_like(r))
    _, d = jvp(lambda a, b, c: fn(a, c, b), (z, t, r), tangents)
    if kind == "sign":
        return v + (t - r)[:, None] * d
    if kind == "time_reversed":  # data at t=1, noise at t=0
        return -v - (t - r)[:, None] * d
    raise ValueError(kind)


@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize("kind", ["tangents_swapped", "sign", "time_reversed"])
def test_wrong_conventions_break_the_identity(kind):
    z, r, t = draw()
    u = average_velocity(z, r, t)
    assert (wrong_target(kind, z, r, t, velocity(z, t)) - u).abs().max() > 1e-2


# -- the draws of (r, t) and the sampler -----------------------------------------------------


def test_time_draws_order_r_below_t_and_set_the_share_of_empty_intervals():
    gen = torch.Generator().manual_seed(0)
    for share, b, equal in [(0.5, 10, 5), (0.25, 10, 2), (0.0, 7, 0), (1.0, 7, 7)]:
        cfg = MP1Config(share_r_equals_t=share)
        r, t = sample_times(b, cfg, torch.device("cpu"), torch.float32, gen)
        assert r.shape == t.shape == (b,) and ((r > 0) & (r <= t) & (t < 1)).all()
        assert int((r == t).sum()) == equal, (share, b)  # floor(share * b), as released


class ConstantNet:
    """A net whose average velocity is `u` everywhere; records the times it is given."""

    def __init__(self, u):
        self.u, self.times = u, []

    def __call__(self, z, times, cond, return_features=False):
        self.times.append(times)
        return self.u.expand_as(z)


@pytest.mark.parametrize("time_input", ["t_r", "t_delta"])
def test_the_sampler_steps_from_noise_at_t_1_to_data_at_t_0(time_input):
    u = torch.tensor([0.5, -2.0])
    net = ConstantNet(u)
    mf = MeanFlow(MP1Config(time_input=time_input), net, None)
    noise = torch.randn(3, 2)
    torch.testing.assert_close(mf.sample(torch.zeros(3, 1), noise, nfe=4), noise - u)
    t = torch.tensor([1.0, 0.75, 0.5, 0.25])
    second = t - 0.25 if time_input == "t_r" else torch.full((4,), 0.25)
    seen = torch.stack([times[0] for times in net.times])  # (step, [t, r or t - r])
    torch.testing.assert_close(seen, torch.stack([t, second], dim=1))


# -- one-step sampling of a conditional bimodal distribution -----------------------------
# MP1's objective learns a conditional bimodal distribution that one network step samples.
#
# The task: two conditions, each a 2-D target made of two tight modes (std 0.02, modes 0.7 to
# 0.9 apart). A MeanFlow net trained on it must, with one network evaluation, put at least 90%
# of the samples within 0.1 of a mode of their own condition and at least 30% near each mode;
# the same net trained with every sample at r = t (plain flow matching) lands near the
# condition's mean at one step, so it must put at most half as many near a mode.
#
# The first test's MP1Config departs from the policy's defaults in three fields, so that a small
# MLP learns the one-step map on two CPU cores in about 15 s; the flow-matching comparison uses
# the same ones (the second test holds the defaults to a lower, measured bar):
# - `dispersive=False`: the dispersive term spreads the hidden features of this MLP, which has
#   no U-Net down-levels to regularise, and slows learning (about 84% near a mode with it);
# - `time_mu=0, time_sigma=1.5` instead of (-0.4, 1.0): a wider logit-normal reaches the long
#   intervals (r near 0, t near 1) that one-step sampling uses (about 88% with the defaults);
# - `adaptive_power=0.75` instead of 0.5 (0.5: about 93%, too close to the 90% bound).
# CFG keeps its default scale 2 (scale 1 gives much the same). The net multiplies z by 8 before
# its first layer, so it can form the sharp boundary between the two modes quickly.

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
