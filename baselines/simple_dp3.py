"""Simple DP3: DP3 with a small U-Net (128, 256, 384), one block per level and one mid block."""

from __future__ import annotations

from dataclasses import dataclass

from baselines.dp3 import DP3Config, DP3Policy


@dataclass(frozen=True)
class SimpleDP3Config(DP3Config):
    """DP3's objective and sampler on a U-Net of about 7.4M parameters."""

    down_dims: tuple[int, ...] = (128, 256, 384)
    blocks_per_level: int = 1
    mid_blocks: int = 1


class SimpleDP3Policy(DP3Policy):
    """DP3 with SimpleDP3Config's sizes."""

    name = "simple_dp3"
    config_class = SimpleDP3Config
