"""The Policy interface's defaults: `network` is the `net` module, `act` is `predict_action`, and
the normaliser is built for the shapes, copied in by `set_normalizer`, saved with the weights."""

from dataclasses import dataclass

import pytest
import torch
from torch import nn

from mp1bench.interface import Policy, Shapes
from mp1bench.nn import MinMaxNormalizer

SHAPES = Shapes(num_points=8, agent_pos_dim=3, action_dim=2)


@dataclass(frozen=True)
class Config:
    pass


class Last(Policy):
    """Repeats a linear map of the last agent position: a policy that draws no noise."""

    name = "last"
    config_class = Config

    def __init__(self, config, shapes, with_net=True):
        super().__init__(config, shapes)
        if with_net:
            self.net = nn.Linear(shapes.agent_pos_dim, shapes.action_dim)

    def compute_loss(self, batch):
        return self.net(batch["agent_pos"]).pow(2).mean(), {}

    def predict_action(self, obs):
        act = self.net(self.normalizer.normalize("agent_pos", obs["agent_pos"][:, -1]))
        return act[:, None].expand(-1, self.shapes.n_action_steps, -1)

    @property
    def nfe(self):
        return 1


def test_network_is_net_and_a_policy_without_one_must_say():
    policy = Last(Config(), SHAPES)
    assert policy.network is policy.net
    with pytest.raises(NotImplementedError, match="Last has no `net` module: define `network`"):
        _ = Last(Config(), SHAPES, with_net=False).network


def test_act_is_predict_action_for_a_policy_that_draws_no_noise():
    policy = Last(Config(), SHAPES)
    obs = {"point_cloud": torch.randn(2, 2, 8, 3), "agent_pos": torch.randn(2, 2, 3)}
    gens = [torch.Generator().manual_seed(i) for i in range(2)]
    torch.testing.assert_close(policy.act(obs, gens), policy.predict_action(obs))
    assert policy.act(obs, gens).shape == (2, SHAPES.n_action_steps, 2)


def test_set_normalizer_copies_the_statistics_into_the_policys_state():
    policy = Last(Config(), SHAPES)
    data = {
        "point_cloud": torch.randn(40, 3),
        "agent_pos": torch.randn(40, 3) * 5,
        "action": torch.randn(40, 2),
    }
    fitted = MinMaxNormalizer.fit(data)
    policy.set_normalizer(fitted)
    assert policy.normalizer is not fitted
    x = data["agent_pos"]
    torch.testing.assert_close(
        policy.normalizer.normalize("agent_pos", x), fitted.normalize("agent_pos", x)
    )
    reloaded = Last(Config(), SHAPES)
    reloaded.load_state_dict(policy.state_dict())  # a checkpoint carries the statistics
    torch.testing.assert_close(
        reloaded.normalizer.normalize("agent_pos", x), fitted.normalize("agent_pos", x)
    )
