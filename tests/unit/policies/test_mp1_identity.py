"""The MeanFlow target is a fixed point of the exact average velocity between Gaussians."""

import pytest
import torch
from torch.func import jvp

from mp1bench.policies.mp1 import meanflow_target

MU = torch.tensor([0.7, -1.3, 0.2], dtype=torch.float64)
S0 = torch.tensor([0.5, 1.5, 0.05], dtype=torch.float64)


@pytest.fixture(autouse=True)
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


@pytest.mark.parametrize("kind", ["tangents_swapped", "sign", "time_reversed"])
def test_wrong_conventions_break_the_identity(kind):
    z, r, t = draw()
    u = average_velocity(z, r, t)
    assert (wrong_target(kind, z, r, t, velocity(z, t)) - u).abs().max() > 1e-2
