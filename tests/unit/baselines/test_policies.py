"""The baseline policies and MP1, loaded through the registry, overfit a tiny fixed dataset."""

from __future__ import annotations

import dataclasses
import time

import pytest
import torch

from mp1bench.interface import Shapes
from mp1bench.nn import MinMaxNormalizer
from mp1bench.registry import get_policy_class

SHAPES = Shapes(num_points=32, agent_pos_dim=3, action_dim=2)
TINY = dict(down_dims=(16, 32), time_embed_dim=16, point_dim=16, state_sizes=(16, 16))
STEPS = {"dp3": 150, "simple_dp3": 150, "flowpolicy": 200, "mp1": 200}
# The error of the sampled actions must fall by MIN_DROP. DP3 and Simple DP3 fall over 100x by
# 150 steps: they predict the clean sample, which here ignores the noise. The one-step methods
# predict a velocity, so their output must carry the noise through with unit gain
# (u(z, 0, 1 | c) = z - x_c for a condition with one action sequence x_c): slower to learn.
# Measured on this tiny dataset (seeded, one thread): MP1 in its released forms 1.7x at 100
# steps, 2.5x at 200, 4.3x at 400, 9.8x at 1000, 18x at 2000 (`python
# benchmarks/meanflow_one_step.py`; the forms before the fidelity fixes stayed at 3-4x even at
# 2000 steps); FlowPolicy 1.4x at 100, 1.8x at 200, 4-5x by 400-1000 (its self-consistency
# target reaches the data only through the draws whose r hits a segment end). So the bounds at
# 200 steps are 2x and 1.5x, and only the clean-sample methods are held to the data's range
# (the one-step methods' actions still leave it by more than the 5% margin at 200 steps).
MIN_DROP = {"dp3": 10.0, "simple_dp3": 10.0, "flowpolicy": 1.5, "mp1": 2.0}
IN_RANGE = {"dp3", "simple_dp3"}


def tiny_windows(n: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """Return n fixed windows with distinct clouds, agent_pos and action sequences."""
    gen = torch.Generator().manual_seed(seed)
    s = SHAPES
    shift = torch.linspace(-1.0, 1.0, n)[:, None, None, None]
    points = 0.2 * torch.randn(n, s.n_obs_steps, s.num_points, 3, generator=gen) + shift
    agent_pos = torch.rand(n, s.n_obs_steps, s.agent_pos_dim, generator=gen) * 4 - 2
    action = torch.rand(n, s.horizon, s.action_dim, generator=gen) * 3 - 1
    return {"point_cloud": points, "agent_pos": agent_pos, "action": action}


def make_policy(name: str, **overrides):
    """Return a tiny policy `name` with a normaliser fit on the tiny dataset, and the data."""
    torch.manual_seed(0)
    cls = get_policy_class(name)
    policy = cls(dataclasses.replace(cls.config_class(), **{**TINY, **overrides}), SHAPES)
    data = tiny_windows()
    policy.set_normalizer(MinMaxNormalizer.fit({k: v for k, v in data.items()}))
    return policy, data


def action_error(policy, data: dict[str, torch.Tensor]) -> tuple[float, torch.Tensor]:
    """Return (mean absolute error of sampled executed actions, the actions)."""
    obs = {k: data[k].repeat(4, *([1] * (data[k].dim() - 1))) for k in data}
    start = SHAPES.n_obs_steps - 1
    target = obs["action"][:, start : start + SHAPES.n_action_steps]
    policy.eval()
    out = policy.predict_action(obs, generator=torch.Generator().manual_seed(1))
    policy.train()
    return (out - target).abs().mean().item(), out


@pytest.mark.parametrize("name", ["dp3", "simple_dp3", "flowpolicy", "mp1"])
def test_overfits_tiny_dataset(name):
    policy, data = make_policy(name)
    before, _ = action_error(policy, data)
    batch = {k: v.repeat(4, *([1] * (v.dim() - 1))) for k, v in data.items()}  # batch 16
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    start = time.perf_counter()
    for _ in range(STEPS[name]):
        loss, logs = policy.compute_loss(batch)
        assert all(
            isinstance(v, float) or (torch.is_tensor(v) and v.dim() == 0) for v in logs.values()
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
    after, out = action_error(policy, data)
    print(
        f"{name}: {before:.3f} -> {after:.4f} ({before / after:.0f}x) "
        f"in {time.perf_counter() - start:.1f} s"
    )
    assert out.shape == (16, SHAPES.n_action_steps, SHAPES.action_dim)
    if name in IN_RANGE:
        lo, hi = data["action"].amin((0, 1)), data["action"].amax((0, 1))
        margin = 0.05 * (hi - lo)
        assert ((out >= lo - margin) & (out <= hi + margin)).all()
    assert after * MIN_DROP[name] <= before, (before, after)


def test_dp3_ddim_timesteps_and_nfe():
    policy, _ = make_policy("dp3")
    assert policy.timesteps().tolist() == list(range(90, -1, -10))
    assert policy.nfe == 10


def test_dp3_sampling_is_deterministic_per_sample():
    policy, data = make_policy("dp3")
    cond = policy.encode(data)
    noise = torch.randn(4, SHAPES.horizon, SHAPES.action_dim)
    with torch.no_grad():
        full = policy.sample(cond, noise)
        again = policy.sample(cond, noise)
        first = policy.sample(cond[:1], noise[:1])
    torch.testing.assert_close(full, again)
    torch.testing.assert_close(full[:1], first, atol=1e-5, rtol=1e-5)


def test_simple_dp3_unet_size():
    cls = get_policy_class("simple_dp3")
    policy = cls(cls.config_class(), Shapes(num_points=512, agent_pos_dim=9, action_dim=4))
    n = sum(p.numel() for p in policy.unet.parameters())
    assert abs(n - 7.4e6) <= 0.02 * 7.4e6, n


@pytest.mark.parametrize("name", ["flowpolicy", "mp1"])
def test_one_step_methods(name):
    policy, _ = make_policy(name)
    assert policy.nfe == 1
