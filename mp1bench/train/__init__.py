"""The one training loop for every policy: AdamW, cosine schedule with warm-up, EMA weights for
every evaluation, periodic evaluation, atomic checkpoints, resume, and failure records."""

from mp1bench.config import eval_epochs
from mp1bench.train.steps import NonFiniteLoss, choose_device, make_optimizer
from mp1bench.train.trainer import Preempted, Trainer, train

__all__ = [
    "NonFiniteLoss",
    "Preempted",
    "Trainer",
    "choose_device",
    "eval_epochs",
    "make_optimizer",
    "train",
]
