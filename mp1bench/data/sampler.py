"""DP3-style windowed sampling of stored episodes, with edge padding, plus train/val splits."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from mp1bench.data.store import EpisodeStore
from mp1bench.errors import UserError
from mp1bench.nn.normalizer import MinMaxNormalizer


def window_indices(
    episode_ends: np.ndarray,
    horizon: int,
    pad_before: int,
    pad_after: int,
    episodes: Sequence[int] | None = None,
) -> np.ndarray:
    """Return (num_windows, horizon) int64 time indices of every window, as DP3's sampler.

    An episode of length L yields windows starting at -pad_before .. L - horizon + pad_after;
    indices outside the episode are clamped to its first/last step (padding by repetition).
    """
    rows: list[np.ndarray] = []
    chosen = range(len(episode_ends)) if episodes is None else episodes
    offsets = np.arange(horizon, dtype=np.int64)
    for i in chosen:
        start = int(episode_ends[i - 1]) if i > 0 else 0
        length = int(episode_ends[i]) - start
        for first in range(-pad_before, length - horizon + pad_after + 1):
            rows.append(start + np.clip(first + offsets, 0, length - 1))
    if not rows:
        return np.zeros((0, horizon), dtype=np.int64)
    return np.stack(rows)


class WindowDataset(Dataset):
    """Windows of `horizon` steps over the chosen episodes of an EpisodeStore.

    Item: {"point_cloud": (To, N, 3), "agent_pos": (To, Ds), "action": (H, Da)} float32
    tensors, To = n_obs_steps (the window's first To frames), H = horizon. Windows are
    padded at episode edges by repeating the first/last frame, with pad_before =
    n_obs_steps - 1 and pad_after = n_action_steps - 1 as in DP3 unless `pad_after` is given
    (MP1's and FlowPolicy's releases pad 3 after while executing 3 actions).
    """

    def __init__(
        self,
        store: EpisodeStore,
        horizon: int,
        n_obs_steps: int,
        n_action_steps: int,
        episodes: Sequence[int] | None = None,
        pad_after: int | None = None,
    ) -> None:
        """Index the windows (raises UserError for inconsistent sizes or unknown episodes)."""
        if not 1 <= n_obs_steps <= horizon or n_action_steps < 1:
            raise UserError(
                f"need 1 <= n_obs_steps <= horizon and n_action_steps >= 1, got "
                f"n_obs_steps={n_obs_steps}, horizon={horizon}, n_action_steps={n_action_steps}"
            )
        if episodes is not None and any(not 0 <= e < store.n_episodes for e in episodes):
            raise UserError(f"episode index out of range 0..{store.n_episodes - 1}: {episodes}")
        self.store = store
        self._on_device: dict[str, torch.Tensor] | None = None  # set by to_device
        self.horizon = horizon
        self.n_obs_steps = n_obs_steps
        self.indices = window_indices(
            store.episode_ends,
            horizon,
            n_obs_steps - 1,
            n_action_steps - 1 if pad_after is None else pad_after,
            episodes,
        )

    def __len__(self) -> int:
        return len(self.indices)

    def to_device(self, device: torch.device | str, share: float = 0.25) -> bool:
        """Keep the arrays and the window table on `device` when they take at most `share` of
        its free memory (batches are then gathered there: the same values, no copy from the
        host per step); return whether they moved (never to the CPU: no free memory known)."""
        device = torch.device(device)
        arrays = {k: self.store.arrays[k] for k in ("point_cloud", "agent_pos", "action")}
        need = sum(a.nbytes for a in arrays.values()) + self.indices.nbytes
        if need > share * free_bytes(device):
            return False
        self._on_device = {
            k: torch.as_tensor(np.ascontiguousarray(a)).to(device) for k, a in arrays.items()
        }
        self._on_device["indices"] = torch.as_tensor(self.indices).to(device)
        return True

    def batch(self, rows: np.ndarray | Sequence[int] | torch.Tensor) -> dict[str, torch.Tensor]:
        """Return the windows `rows` stacked, exactly as a DataLoader would collate them, in
        one gather per array instead of one `__getitem__` per window (on the dataset's device
        after `to_device`)."""
        held = self._on_device
        if held is not None:
            if not isinstance(rows, torch.Tensor):
                rows = torch.as_tensor(np.asarray(rows, dtype=np.int64))
            idx = held["indices"][rows.to(held["indices"].device)]
            obs = idx[:, : self.n_obs_steps]
            return {
                "point_cloud": held["point_cloud"][obs],
                "agent_pos": held["agent_pos"][obs],
                "action": held["action"][idx],
            }
        idx = self.indices[np.asarray(rows, dtype=np.int64)]
        arrays = self.store.arrays
        obs = idx[:, : self.n_obs_steps]
        return {
            "point_cloud": torch.from_numpy(np.ascontiguousarray(arrays["point_cloud"][obs])),
            "agent_pos": torch.from_numpy(np.ascontiguousarray(arrays["agent_pos"][obs])),
            "action": torch.from_numpy(np.ascontiguousarray(arrays["action"][idx])),
        }

    def epoch(self, batch_size: int, generator: torch.Generator) -> Iterator[dict]:
        """Yield one shuffled epoch of batches: the same windows in the same order as
        `DataLoader(self, batch_size, shuffle=True, generator=generator)`, which draws its
        workers' base seed from the generator and then one permutation."""
        torch.empty((), dtype=torch.int64).random_(generator=generator)  # DataLoader's base seed
        order: Any = torch.randperm(len(self), generator=generator)
        if self._on_device is not None:  # one copy to the device per epoch, none per batch
            order = order.to(self._on_device["indices"].device)
        else:
            order = order.numpy()
        for first in range(0, len(order), batch_size):
            yield self.batch(order[first : first + batch_size])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        idx = self.indices[i]
        obs_idx = idx[: self.n_obs_steps]
        arrays = self.store.arrays
        return {
            "point_cloud": torch.from_numpy(np.ascontiguousarray(arrays["point_cloud"][obs_idx])),
            "agent_pos": torch.from_numpy(np.ascontiguousarray(arrays["agent_pos"][obs_idx])),
            "action": torch.from_numpy(np.ascontiguousarray(arrays["action"][idx])),
        }


def free_bytes(device: torch.device) -> int:
    """Return the free memory of a CUDA `device` in bytes (0 for any other device)."""
    if device.type != "cuda":
        return 0
    return int(torch.cuda.mem_get_info(device)[0])


def split_episodes(
    n_episodes: int, val_ratio: float, seed: int = 42
) -> tuple[list[int], list[int]]:
    """Return (train, val) episode indices; as DP3, at least one episode is held out when
    val_ratio > 0 and at least one is kept for training."""
    if n_episodes < 1:
        raise UserError("cannot split an empty store")
    n_val = 0
    if val_ratio > 0 and n_episodes > 1:
        n_val = min(max(1, round(n_episodes * val_ratio)), n_episodes - 1)
    val = sorted(np.random.default_rng(seed).choice(n_episodes, size=n_val, replace=False).tolist())
    train = [i for i in range(n_episodes) if i not in set(val)]
    return train, val


def fit_arrays(store: EpisodeStore) -> dict[str, np.ndarray]:
    """Return the arrays a per-dimension normaliser fits on: {"point_cloud": (T*N, 3),
    "agent_pos": (T, Ds), "action": (T, Da)} over every episode of the store."""
    pc = store.arrays["point_cloud"]
    return {
        "point_cloud": pc.reshape(-1, pc.shape[-1]),
        "agent_pos": store.arrays["agent_pos"],
        "action": store.arrays["action"],
    }


def build_dataset(store: EpisodeStore, cfg: Any) -> tuple[WindowDataset, MinMaxNormalizer]:
    """Return (training windows, normaliser) of a demo store under a TrainConfig `cfg`: the
    windows of the episodes left after the `val_ratio` split (DP3's seeded split), padded
    `pad_after` steps past each end; the normaliser fit on every episode, held-out ones
    included (as DP3's and MP1's release)."""
    train_episodes, _ = split_episodes(store.n_episodes, cfg.val_ratio)
    dataset = WindowDataset(
        store,
        cfg.horizon,
        cfg.n_obs_steps,
        cfg.n_action_steps,
        episodes=train_episodes,
        pad_after=cfg.pad_after_steps,
    )
    return dataset, MinMaxNormalizer.fit(fit_arrays(store))
