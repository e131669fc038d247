"""The shared U-Net policy: sizes checked, the observation window's first steps encoded,
actions normalised for the loss, the executed slice of the sampled sequence in env units,
each episode's noise from its own generator."""

import re
from dataclasses import dataclass

import pytest
import torch

from mp1bench.errors import UserError
from mp1bench.interface import Shapes
from mp1bench.nn import MinMaxNormalizer
from mp1bench.policies.base import UnetPolicy, UnetPolicyConfig

SHAPES = Shapes(num_points=16, agent_pos_dim=3, action_dim=2, horizon=8, n_obs_steps=2)


@dataclass(frozen=True)
class EchoConfig(UnetPolicyConfig):
    pass


class Echo(UnetPolicy):
    """Samples the noise itself (so actions are the unnormalised noise); its loss is the
    largest normalised action."""

    name = "echo"
    config_class = EchoConfig

    @property
    def nfe(self):
        return 1

    def loss(self, action, cond):
        return action.abs().max(), {"cond_dim": cond.shape[1]}

    def sample(self, cond, noise):
        return noise


TINY = dict(down_dims=(8, 16), time_embed_dim=8, point_dim=8, state_sizes=(8,))


def echo(**overrides):
    torch.manual_seed(0)
    policy = Echo(EchoConfig(**{**TINY, **overrides}), SHAPES)
    data = {
        "point_cloud": torch.randn(50, 3),
        "agent_pos": torch.randn(50, 3),
        "action": torch.rand(50, 2) * 10,
    }  # actions in [0, 10]
    policy.set_normalizer(MinMaxNormalizer.fit(data))
    return policy


def window(b, steps=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "point_cloud": torch.randn(b, steps, 16, 3, generator=g),
        "agent_pos": torch.randn(b, steps, 3, generator=g),
    }


@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"down_dims": (12, 16)}, "multiple of n_groups=8"),
        ({"down_dims": ()}, "non-empty list"),
        ({"mid_blocks": -1}, "mid_blocks=-1 must be >= 0"),
        ({"time_combine": "mean"}, "time_combine"),
    ],
)
def test_bad_sizes_are_refused(overrides, words):
    with pytest.raises(UserError, match=words):
        EchoConfig(**{**TINY, **overrides})


def test_the_horizon_must_halve_at_every_downsample():
    with pytest.raises(UserError, match=re.escape("horizon 6 must be divisible by 2^2")):
        Echo(EchoConfig(**{**TINY, "down_dims": (8, 16, 24)}), Shapes(16, 3, 2, horizon=6))


def test_actions_are_the_executed_steps_of_the_sequence_in_env_units():
    policy = echo()
    obs = window(3)
    noise = torch.rand(3, SHAPES.horizon, 2) * 2 - 1
    act = policy.predict_action(obs, noise=noise)
    start = SHAPES.n_obs_steps - 1  # the step of the last observation, then the next ones
    expected = policy.normalizer.unnormalize("action", noise)[:, start : start + 3]
    torch.testing.assert_close(act, expected)
    assert act.shape == (3, SHAPES.n_action_steps, 2) and act.min() >= 0 and act.max() <= 10


def test_only_the_first_n_obs_steps_are_encoded_and_the_loss_sees_normalised_actions():
    policy = echo()
    obs = window(4, steps=3)
    first = {k: v[:, :2] for k, v in obs.items()}
    torch.testing.assert_close(policy.encode(obs), policy.encode(first))
    actions = torch.rand(4, SHAPES.horizon, 2) * 10
    # the action statistics of these actions: normalised, the largest is 1 (in data units ~10)
    policy.normalizer.load_state_dict(
        MinMaxNormalizer.fit({"action": actions}).state_dict(), strict=False
    )
    loss, logs = policy.compute_loss({**obs, "action": actions})
    assert loss == pytest.approx(1.0) and logs["cond_dim"] == policy.encoder.out_dim


def test_each_episode_draws_its_noise_from_its_own_generator():
    policy = echo()
    obs = window(3)
    together = policy.act(obs, [torch.Generator().manual_seed(s) for s in (5, 6, 7)])
    for i, s in enumerate((5, 6, 7)):
        alone = {k: v[i : i + 1] for k, v in obs.items()}
        one = policy.predict_action(alone, generator=torch.Generator().manual_seed(s))
        torch.testing.assert_close(together[i : i + 1], one)
    assert not torch.allclose(together[0], together[1])
