"""Tests of DP3-style windowed sampling on a tiny hand-made store."""

from pathlib import Path

import numpy as np
import pytest
import torch

from mp1bench.data import sampler
from mp1bench.data.sampler import WindowDataset, fit_arrays, split_episodes, window_indices
from mp1bench.data.store import EpisodeStore


def tiny_store(lengths=(5, 3)) -> EpisodeStore:
    total = sum(lengths)
    t = np.arange(total, dtype=np.float32)
    arrays = {
        "point_cloud": np.broadcast_to(t[:, None, None], (total, 4, 3)).copy(),
        "agent_pos": np.stack([t, -t], axis=1),
        "action": np.stack([t] * 2, axis=1) + 100,
    }
    return EpisodeStore(Path("mem"), arrays, np.cumsum(lengths).astype(np.int64), {})


def test_windows_pad_at_episode_edges_like_dp3():
    idx = window_indices(np.array([5, 8]), horizon=4, pad_before=1, pad_after=2)
    # episode 0 (steps 0..4): starts -1..3; episode 1 (steps 5..7): starts -1..1
    expected = [
        [0, 0, 1, 2], [0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 4], [3, 4, 4, 4],
        [5, 5, 6, 7], [5, 6, 7, 7], [6, 7, 7, 7],
    ]  # fmt: skip
    np.testing.assert_array_equal(idx, expected)


def test_dataset_items_have_obs_then_actions():
    ds = WindowDataset(tiny_store(), horizon=4, n_obs_steps=2, n_action_steps=3)
    assert len(ds) == 8
    first = ds[0]
    assert first["point_cloud"].shape == (2, 4, 3) and first["point_cloud"].dtype == torch.float32
    assert first["agent_pos"].shape == (2, 2) and first["action"].shape == (4, 2)
    np.testing.assert_array_equal(first["agent_pos"][:, 0].numpy(), [0, 0])  # padded start
    np.testing.assert_array_equal(first["action"][:, 0].numpy(), [100, 100, 101, 102])
    last = ds[len(ds) - 1]  # last window of episode 1 never crosses into another episode
    np.testing.assert_array_equal(last["point_cloud"][:, 0, 0].numpy(), [6, 7])
    np.testing.assert_array_equal(last["action"][:, 0].numpy(), [106, 107, 107, 107])


def test_episode_subset_and_split():
    ds = WindowDataset(tiny_store(), horizon=4, n_obs_steps=2, n_action_steps=3, episodes=[1])
    assert len(ds) == 3 and ds[0]["agent_pos"][0, 0] == 5
    train, val = split_episodes(20, 0.02, seed=0)
    assert len(val) == 1 and len(train) == 19 and not set(train) & set(val)
    assert split_episodes(1, 0.5) == ([0], [])
    fit = fit_arrays(tiny_store())
    assert fit["point_cloud"].shape == (8 * 4, 3) and fit["action"].shape == (8, 2)


def test_epoch_batches_equal_a_shuffled_dataloader():
    ds = WindowDataset(tiny_store(), horizon=4, n_obs_steps=2, n_action_steps=3, pad_after=3)
    ours = list(ds.epoch(3, torch.Generator().manual_seed(7)))
    loader = torch.utils.data.DataLoader(
        ds, batch_size=3, shuffle=True, generator=torch.Generator().manual_seed(7)
    )
    theirs = list(loader)
    assert len(ours) == len(theirs) > 1
    for a, b in zip(ours, theirs):
        assert a.keys() == b.keys()
        for key in a:
            assert torch.equal(a[key], b[key]) and a[key].dtype == b[key].dtype


def tiny_dataset():
    return WindowDataset(tiny_store(), horizon=4, n_obs_steps=2, n_action_steps=3, pad_after=3)


def test_held_on_the_device_gives_the_same_batches(monkeypatch):
    host = list(tiny_dataset().epoch(3, torch.Generator().manual_seed(7)))
    monkeypatch.setattr(sampler, "free_bytes", lambda device: 10**9)  # a device with room
    held = tiny_dataset()
    assert held.to_device("cpu")  # the CPU stands in for the GPU
    ours = list(held.epoch(3, torch.Generator().manual_seed(7)))
    assert len(ours) == len(host) > 1
    for a, b in zip(ours, host):
        for key in a:
            assert torch.equal(a[key], b[key]) and a[key].dtype == b[key].dtype


@pytest.mark.parametrize("free, moved", [(0, False), (1000, False), (10**6, True)])
def test_held_only_when_it_fits(monkeypatch, free, moved):
    monkeypatch.setattr(sampler, "free_bytes", lambda device: free)  # needs 4 x ~300 B
    assert tiny_dataset().to_device("meta") is moved
