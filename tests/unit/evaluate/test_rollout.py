"""Evaluation rollouts: per-episode noise, early stop, lockstep batches, batch-1 latency."""

import numpy as np
import pytest
import torch

from mp1bench.errors import UserError
from mp1bench.evaluate import LATENCY_CALLS, episode_generator, rollout


class CountingEnv:
    """A 1-d env: success once the summed actions pass a threshold; counts renders."""

    can_skip_observe = True

    def __init__(self, episode_length: int = 30, threshold: float = 3.0) -> None:
        self.episode_length = episode_length
        self.threshold = threshold
        self.renders = 0

    def reset(self, seed=None):
        self.seed, self.steps, self.pos = seed, 0, 0.0
        return self._obs(), {}

    def _obs(self):
        self.renders += 1
        return {"x": np.array([self.pos, self.seed], np.float32)}

    def step(self, action, observe=True):
        self.steps += 1
        self.pos += float(action[0])
        success = self.pos >= self.threshold
        obs = self._obs() if observe else None
        return obs, float(action[0]), False, self.steps >= self.episode_length, {"success": success}


def noisy_act(window, generators):
    """Actions that depend on the observation window and on each episode's own noise."""
    x = window["x"]
    noise = torch.stack([torch.rand(3, generator=g) for g in generators])
    return (0.1 + 0.4 * noise + 0.01 * x[:, -1, :1]).unsqueeze(-1)


def test_an_episode_does_not_depend_on_the_episodes_before_it():
    alone = rollout(CountingEnv(), noisy_act, [7], 2, "any")
    after_others = rollout(CountingEnv(), noisy_act, [3, 5, 7], 2, "any")
    assert after_others.success_step[2] == alone.success_step[0]
    assert after_others.reward[2] == alone.reward[0]


def test_early_stop_and_skipped_renders_keep_every_outcome():
    seeds = list(range(1, 12, 2))
    full_env, fast_env = CountingEnv(), CountingEnv()
    full_env.can_skip_observe = False
    full = rollout(full_env, noisy_act, seeds, 2, "any", early_stop=False)
    fast = rollout(fast_env, noisy_act, seeds, 2, "any")
    assert fast.success == full.success and any(fast.success)
    assert fast.success_step == full.success_step
    assert all(s <= 30 for s in fast.steps) and sum(fast.steps) < sum(full.steps)
    assert fast_env.renders < full_env.renders
    # the reward of a stopped episode is its reward so far
    assert all(f <= g + 1e-9 for f, g in zip(fast.reward, full.reward))


def test_final_rule_never_stops_early():
    res = rollout(CountingEnv(episode_length=12), noisy_act, [1, 3], 2, "final")
    assert res.steps == [12, 12]


def test_lockstep_batch_equals_sequential_for_a_rowwise_policy():
    seeds = list(range(1, 16, 2))
    seq = rollout(CountingEnv(), noisy_act, seeds, 2, "any")
    envs = [CountingEnv() for _ in range(3)]
    batched = rollout(envs, noisy_act, seeds, 2, "any")
    assert batched.success == seq.success and batched.seeds == seeds
    assert batched.success_step == seq.success_step and batched.reward == seq.reward
    # latency is a batch-1 figure timed beside the batched calls
    assert 0 < len(batched.infer_ms) <= LATENCY_CALLS and batched.infer_ms_batch
    assert batched.record()["infer_ms_batch_median"] is not None


def test_episode_generator_is_seeded_from_the_episode_seed():
    a = torch.rand(4, generator=episode_generator(11))
    b = torch.rand(4, generator=episode_generator(11))
    assert torch.equal(a, b) and not torch.equal(a, torch.rand(4, generator=episode_generator(13)))


def test_success_step_only_for_episodes_that_count_as_successes():
    def there_and_back(window, generators):  # forward past the threshold, then back for good
        now, before = window["x"][:, -1, 0], window["x"][:, 0, 0]
        forward = ((now > before) | ((now == 0) & (before == 0))) & (now < 3.5)
        return torch.where(forward, 0.5, -0.5).reshape(-1, 1, 1).expand(-1, 3, 1).clone()

    # "final": past the threshold mid-way, below it at the end: a failure with no step
    final = rollout(CountingEnv(episode_length=30), there_and_back, [1], 2, "final")
    assert final.success == [False] and final.success_step == [None]
    anyrule = rollout(CountingEnv(episode_length=30), there_and_back, [1], 2, "any")
    assert anyrule.success == [True] and anyrule.success_step == [6]
    tail = rollout(CountingEnv(episode_length=30), there_and_back, [1], 2, "final", tail=2)
    assert tail.success == [0.0] and tail.success_step == [None]


@pytest.mark.parametrize(
    ("act", "match"),
    [
        (lambda w, g: torch.full((len(g), 3, 1), float("nan")), "non-finite"),
        (lambda w, g: torch.zeros(len(g) - 1, 3, 1), "for 3 episodes"),
        (lambda w, g: torch.zeros(len(g), 0, 1), "n_action_steps >= 1"),
        (lambda w, g: torch.zeros(len(g), 3, 2), "action_dim=1"),
        (lambda w, g: [[0.0]] * len(g), "expected a tensor"),
    ],
)
def test_bad_actions_end_the_evaluation_with_one_line(act, match):
    envs = [CountingEnv() for _ in range(3)]
    with pytest.raises(UserError, match=match):
        rollout(envs, act, [1, 3, 5], 2, "any", action_dim=1)
