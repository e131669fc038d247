"""The conditional U-Net: DP3's and Simple DP3's sizes, output shape and the down-level taps."""

import pytest
import torch

from mp1bench.nn import ConditionalUnet1D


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
