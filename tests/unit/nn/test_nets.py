"""Shared blocks: U-Net sizes, feature taps, encoder shapes, EMA schedule, normalizer."""

import numpy as np
import pytest
import torch

from mp1bench.nn import EMA, ConditionalUnet1D, MinMaxNormalizer, ObsEncoder, ema_decay


def n_params(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def test_dp3_and_simple_dp3_parameter_counts():
    dp3 = ConditionalUnet1D(4, 256, down_dims=(512, 1024, 2048), kernel_size=5)
    assert n_params(dp3) == pytest.approx(255e6, rel=0.02)
    simple = ConditionalUnet1D(4, 256, down_dims=(128, 256, 384), blocks_per_level=1, mid_blocks=1)
    assert n_params(simple) == pytest.approx(7.4e6, rel=0.02)


def test_unet_shapes_and_feature_taps():
    net = ConditionalUnet1D(4, 10, n_times=2, down_dims=(16, 32, 64), time_embed_dim=8)
    out, feats = net(torch.randn(3, 4, 4), torch.rand(3, 2), torch.randn(3, 10), True)
    assert out.shape == (3, 4, 4)
    assert [f.shape for f in feats] == [(3, 16, 4), (3, 32, 2)]  # levels followed by a downsample


def test_obs_encoder_condition_size():
    enc = ObsEncoder(agent_pos_dim=9, n_obs_steps=2)
    c = enc(torch.randn(5, 2, 100, 3), torch.randn(5, 2, 9))
    assert c.shape == (5, 256) == (5, enc.out_dim)


def test_ema_decay_schedule_and_average():
    assert ema_decay(0) == ema_decay(1) == 0.0
    assert ema_decay(10) == pytest.approx(1 - 10**-0.75)
    assert ema_decay(10**9) == 0.9999
    model = torch.nn.Linear(2, 1)
    ema = EMA(model)
    ema.update(model)  # decay 0: a copy
    ema.update(model)
    torch.testing.assert_close(ema.model.weight, model.weight)
    with torch.no_grad():
        model.weight.add_(1.0)
    d = ema.update(model)
    expected = model.weight - (1 - d) * 0 - d * 1.0
    torch.testing.assert_close(ema.model.weight, expected)


def test_normalizer_maps_to_unit_range_and_back():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3)) * [1, 10, 0] + [0, 5, 2]  # last dimension constant
    norm = MinMaxNormalizer.fit({"a": x})
    y = norm.normalize("a", torch.as_tensor(x, dtype=torch.float32))
    assert y[:, :2].min() == pytest.approx(-1, abs=1e-5)
    assert y[:, :2].max() == pytest.approx(1, abs=1e-5)
    assert y[:, 2].abs().max() < 1e-5  # shifted by its minimum
    back = norm.unnormalize("a", y)
    np.testing.assert_allclose(back.numpy(), x, atol=1e-4)


def test_normalizer_indexed_by_key_as_dp3_code_writes_it():
    from mp1bench.nn.normalizer import MinMaxNormalizer

    data = {"action": torch.randn(50, 4) * 3 + 1, "agent_pos": torch.randn(50, 9)}
    norm = MinMaxNormalizer.fit(data)
    x = data["action"][:5]
    assert torch.equal(norm["action"].normalize(x), norm.normalize("action", x))
    assert torch.allclose(norm["action"].unnormalize(norm["action"].normalize(x)), x, atol=1e-5)
    with pytest.raises(KeyError, match="no key 'actoin'"):
        norm["actoin"]
