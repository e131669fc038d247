"""The min-max normalizer: data to [-1, 1] and back, a constant dimension only shifted, the
statistics carried by the state dict, DP3's `normalizer[key]` form."""

import numpy as np
import pytest
import torch

from mp1bench.nn import MinMaxNormalizer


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
    data = {"action": torch.randn(50, 4) * 3 + 1, "agent_pos": torch.randn(50, 9)}
    norm = MinMaxNormalizer.fit(data)
    x = data["action"][:5]
    assert torch.equal(norm["action"].normalize(x), norm.normalize("action", x))
    assert torch.allclose(norm["action"].unnormalize(norm["action"].normalize(x)), x, atol=1e-5)
    with pytest.raises(KeyError, match="no key 'actoin'"):
        norm["actoin"]


def test_fit_reduces_over_every_leading_dim_and_the_state_dict_carries_it():
    clouds = torch.randn(4, 2, 30, 3) * torch.tensor([1.0, 2.0, 3.0])  # (B, To, N, 3)
    norm = MinMaxNormalizer.fit({"point_cloud": clouds})
    y = norm.normalize("point_cloud", clouds)
    torch.testing.assert_close(y.amin((0, 1, 2)), -torch.ones(3))
    torch.testing.assert_close(y.amax((0, 1, 2)), torch.ones(3))
    fresh = MinMaxNormalizer({"point_cloud": 3})  # as a policy builds it, before loading weights
    assert not torch.allclose(fresh.normalize("point_cloud", clouds), y)
    fresh.load_state_dict(norm.state_dict())
    torch.testing.assert_close(fresh.normalize("point_cloud", clouds), y)
