"""The fast inference path (preallocated noise, inference mode) gives the plain path's actions for
the same generator or noise, and falls back to the plain path for calls it was not enabled for."""

import pytest
import torch

from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, random_batch

SHAPES = Shapes(num_points=32, agent_pos_dim=4, action_dim=3, horizon=4, n_obs_steps=2)
TINY = {"all": {"down_dims": [8, 16, 32]}}


@pytest.mark.parametrize("method", ["mp1", "dp3"])
def test_the_fast_path_draws_the_plain_paths_numbers(method):
    policy = build_policy(method, SHAPES, "cpu", "cpu", TINY)
    obs = random_batch(SHAPES, 1, "cpu", seed=3)
    plain = policy.predict_action(obs, generator=torch.Generator().manual_seed(7))
    policy.enable_fast_inference(batch=1)
    assert policy.fast_inference
    fast = policy.predict_action(obs, generator=torch.Generator().manual_seed(7))
    torch.testing.assert_close(fast, plain, rtol=0, atol=0)
    noise = policy.draw_noise(1, torch.Generator().manual_seed(11))
    torch.testing.assert_close(
        policy.predict_action(obs, noise=noise),
        (policy.disable_fast_inference(), policy.predict_action(obs, noise=noise))[1],
        rtol=0,
        atol=0,
    )


def test_another_batch_size_falls_back_to_the_plain_path():
    policy = build_policy("mp1", SHAPES, "cpu", "cpu", TINY).enable_fast_inference(batch=1)
    obs = random_batch(SHAPES, 3, "cpu", seed=1)
    assert not policy._fast.accepts(obs, None)
    out = policy.predict_action(obs, generator=torch.Generator().manual_seed(0))
    assert out.shape == (3, SHAPES.n_action_steps, SHAPES.action_dim)
    policy.disable_fast_inference()
    again = policy.predict_action(obs, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(out, again, rtol=0, atol=0)


def test_a_cuda_graph_needs_a_cuda_device():
    policy = build_policy("mp1", SHAPES, "cpu", "cpu", TINY)
    with pytest.raises(ValueError, match="CUDA"):
        policy.enable_fast_inference(cuda_graph=True)
