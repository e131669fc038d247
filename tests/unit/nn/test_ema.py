"""The EMA: its decay schedule and average, and the fused multi-tensor lerp, the same numbers
as the per-tensor mul_/add_ loop to rounding, and exactly the model at decay 0."""

import copy

import pytest
import torch
from torch import nn
from torch.utils._python_dispatch import TorchDispatchMode

from mp1bench.nn.ema import EMA, ema_decay


class Ops(TorchDispatchMode):
    """Counts the aten ops run under it, by name."""

    def __init__(self) -> None:
        super().__init__()
        self.names: list[str] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.names.append(func.overloadpacket.__name__)
        return func(*args, **(kwargs or {}))


def model() -> nn.Module:
    torch.manual_seed(0)
    return nn.Sequential(nn.Linear(5, 7), nn.BatchNorm1d(7), nn.Linear(7, 3))


def test_fused_update_equals_the_loop_to_rounding():
    net = model()
    ema, ref = EMA(net), copy.deepcopy(net)
    for step in range(6):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn_like(p))
            net[1].running_mean.add_(1.0)
        decay = ema_decay(step)
        with torch.no_grad():  # the update as a loop over tensors (the code before fusion)
            for avg, new in zip(ref.parameters(), net.parameters()):
                avg.mul_(decay).add_(new, alpha=1.0 - decay)
            for avg, new in zip(ref.buffers(), net.buffers()):
                avg.copy_(new)
        assert ema.update(net) == decay
        for a, b in zip(ema.model.state_dict().values(), ref.state_dict().values()):
            torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-6)
            if decay == 0.0:  # the first updates copy the model exactly
                assert torch.equal(a, b)


def test_one_kernel_per_operation_not_one_per_tensor():
    net = model()
    ema = EMA(net)
    with Ops() as ops:
        ema.update(net)
    assert ops.names.count("_foreach_lerp_") == 1
    assert not {"mul_", "add_", "lerp_", "copy_", "_foreach_mul_"} & set(ops.names)


def test_ema_decay_schedule_and_average():
    assert ema_decay(0) == ema_decay(1) == 0.0
    assert ema_decay(10) == pytest.approx(1 - 10**-0.75)
    assert ema_decay(10**9) == 0.9999
    model = torch.nn.Linear(2, 1)
    ema = EMA(model)
    ema.update(model)  # decay 0: a copy
    ema.update(model)
    torch.testing.assert_close(ema.model.weight, model.weight)
    with torch.no_grad():
        model.weight.add_(1.0)
    d = ema.update(model)
    expected = model.weight - (1 - d) * 0 - d * 1.0
    torch.testing.assert_close(ema.model.weight, expected)
