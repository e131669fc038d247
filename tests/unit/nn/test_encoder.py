"""The observation encoder: condition size, and a cloud's features independent of point order."""

import torch

from mp1bench.nn import ObsEncoder, PointEncoder, StateMLP


def test_obs_encoder_condition_size():
    enc = ObsEncoder(agent_pos_dim=9, n_obs_steps=2)
    c = enc(torch.randn(5, 2, 100, 3), torch.randn(5, 2, 9))
    assert c.shape == (5, 256) == (5, enc.out_dim)


def test_point_features_ignore_the_order_of_the_points():
    torch.manual_seed(0)
    enc = PointEncoder(out_dim=8, hidden=(16, 32))
    cloud = torch.randn(2, 50, 3)
    shuffled = cloud[:, torch.randperm(50)]
    torch.testing.assert_close(enc(shuffled), enc(cloud))
    assert not torch.allclose(enc(cloud[:, :25]), enc(cloud))  # but not of which points


def test_state_mlp_has_no_activation_after_its_last_layer():
    torch.manual_seed(0)
    mlp = StateMLP(3, (8, 4))
    assert [type(m).__name__ for m in mlp.mlp] == ["Linear", "ReLU", "Linear"]
    assert mlp.out_dim == 4 and (mlp(torch.randn(64, 3)) < 0).any()
