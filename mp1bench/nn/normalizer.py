"""Per-dimension min-max normalisation to [-1, 1], stored as buffers so checkpoints carry it."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

RANGE_EPS = 1e-4


class MinMaxNormalizer(nn.Module):
    """Maps each key's last dimension to [-1, 1] with the per-dimension min and max it was fit on.

    A dimension whose range is below 1e-4 is only shifted by its minimum (scale 1, offset -min),
    as DP3's LinearNormalizer does.
    """

    def __init__(self, dims: Mapping[str, int]) -> None:
        super().__init__()
        self.keys = sorted(dims)
        for key in self.keys:
            self.register_buffer(f"{key}_scale", torch.ones(dims[key]))
            self.register_buffer(f"{key}_offset", torch.zeros(dims[key]))

    @classmethod
    def fit(cls, arrays: Mapping[str, np.ndarray | torch.Tensor]) -> MinMaxNormalizer:
        """Return a normalizer fit on arrays of shape (..., D), reduced over all leading dims."""
        data = {k: torch.as_tensor(np.asarray(v), dtype=torch.float64) for k, v in arrays.items()}
        norm = cls({k: v.shape[-1] for k, v in data.items()})
        for key, value in data.items():
            flat = value.reshape(-1, value.shape[-1])
            lo, hi = flat.amin(0), flat.amax(0)
            span = hi - lo
            small = span < RANGE_EPS
            scale = torch.where(small, torch.ones_like(span), 2.0 / span.clamp_min(RANGE_EPS))
            offset = torch.where(small, -lo, -1.0 - scale * lo)
            getattr(norm, f"{key}_scale").copy_(scale)
            getattr(norm, f"{key}_offset").copy_(offset)
        return norm

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """Return x (..., D) mapped to [-1, 1]."""
        return x * getattr(self, f"{key}_scale") + getattr(self, f"{key}_offset")

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """Return x (..., D) mapped back to the data's units."""
        return (x - getattr(self, f"{key}_offset")) / getattr(self, f"{key}_scale")

    def __getitem__(self, key: str) -> KeyNormalizer:
        """Return the normaliser of one key, DP3's LinearNormalizer form:
        `normalizer["action"].normalize(x)` is `normalizer.normalize("action", x)`."""
        if key not in self.keys:
            raise KeyError(f"no key {key!r}; keys: {', '.join(self.keys)}")
        return KeyNormalizer(self, key)


class KeyNormalizer:
    """One key of a MinMaxNormalizer (`normalizer[key]`), with normalize / unnormalize."""

    def __init__(self, parent: MinMaxNormalizer, key: str) -> None:
        self.parent, self.key = parent, key

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """Return x (..., D) mapped to [-1, 1]."""
        return self.parent.normalize(self.key, x)

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        """Return x (..., D) mapped back to the data's units."""
        return self.parent.unnormalize(self.key, x)
