"""Shared network blocks: point and state encoders, the conditional 1-D U-Net, EMA, normalizer."""

from mp1bench.nn.ema import EMA, ema_decay
from mp1bench.nn.encoder import ObsEncoder, PointEncoder, StateMLP
from mp1bench.nn.normalizer import MinMaxNormalizer
from mp1bench.nn.unet import ConditionalUnet1D

__all__ = [
    "EMA",
    "ConditionalUnet1D",
    "MinMaxNormalizer",
    "ObsEncoder",
    "PointEncoder",
    "StateMLP",
    "ema_decay",
]
