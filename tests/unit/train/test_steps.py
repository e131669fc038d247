"""The training loop's steps: an epoch that lowers the loss and counts its steps, a non-finite
loss stopped with its step named, the warm-up and cosine schedule, and CPU-only checkpoints."""

import math

import pytest
import torch

from mp1bench.config import TrainConfig
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, random_batch
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.train import steps

SHAPES = Shapes(num_points=32, agent_pos_dim=4, action_dim=3, horizon=4, n_obs_steps=2)
TINY = {"all": {"down_dims": [8, 16, 32]}}


def loop_of(method="dp3", cfg=None, steps_per_epoch=4):
    torch.manual_seed(0)
    policy = build_policy(method, SHAPES, "cpu", "cpu", TINY)
    cfg = cfg or TrainConfig(warmup_steps=2, lr=1e-3)
    opt = steps.make_optimizer(policy, cfg)
    sched = steps.make_schedule(opt, cfg, steps_per_epoch)
    return steps.Loop(policy, opt, sched, EMA(policy), NullLogger())


def test_epochs_lower_the_loss_on_a_fixed_batch_and_count_their_steps():
    """The whole 30-epoch schedule: the loss settles near 0.54 of the first epoch's (1 or 2
    threads). Midway, while the rate is high, one epoch's loss (fresh noise each step) swings
    around 0.6, so a single mid-schedule epoch against 0.6 passed or failed by thread count."""
    loop = loop_of(cfg=TrainConfig(warmup_steps=1, lr=3e-3, epochs=30), steps_per_epoch=4)
    data = [random_batch(SHAPES, 16, "cpu", actions=True, seed=0)] * 4
    losses = [steps.train_epoch(loop, data, torch.device("cpu"), e) for e in range(30)]
    assert loop.step == 120
    settled = sum(losses[-5:]) / 5
    assert settled < 0.6 * losses[0], (losses[0], settled)


def test_a_non_finite_loss_stops_the_epoch_naming_its_step():
    loop = loop_of()
    data = [random_batch(SHAPES, 4, "cpu", actions=True, seed=i) for i in range(3)]
    data[1]["action"] = data[1]["action"] * math.nan
    with pytest.raises(steps.NonFiniteLoss, match=r"at epoch 5, step 1"):
        steps.train_epoch(loop, data, torch.device("cpu"), 5)


def test_the_schedule_warms_up_then_decays_to_zero_at_the_last_step():
    cfg = TrainConfig(warmup_steps=4, lr=1e-3, epochs=2)
    loop = loop_of(cfg=cfg, steps_per_epoch=10)  # 30 steps: epochs 0..2
    lrs = []
    for _ in range(30):
        lrs.append(loop.sched.get_last_lr()[0])
        loop.opt.step()
        loop.sched.step()
    assert lrs[0] == 0.0 and lrs[1] < lrs[2] < lrs[3] < lrs[4] == pytest.approx(1e-3)
    assert all(a >= b for a, b in zip(lrs[4:], lrs[5:]))
    assert loop.sched.get_last_lr()[0] == pytest.approx(0.0, abs=1e-12)


def test_a_checkpoint_holds_only_cpu_tensors_and_plain_values():
    state = steps.host_copy({"a": torch.ones(2), "b": [torch.zeros(1), 3], "c": (torch.ones(1),)})
    assert isinstance(state["b"], list) and isinstance(state["c"], tuple)
    assert state["b"][1] == 3 and all(t.device.type == "cpu" for t in (state["a"], *state["c"]))
    ckpt = loop_of().checkpoint(epoch=2)
    assert ckpt["epoch"] == 2 and ckpt["step"] == 0
    assert {"policy", "ema", "optimizer", "scheduler"} <= ckpt.keys()
