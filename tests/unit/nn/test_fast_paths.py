"""The training fast paths compute the same math: the live-taps convolution (its rule both
ways), the U-Net's JVP by hand against torch.func.jvp at every profile's U-Net shape, every
layer with a tangent rule, MP1's fast loss against the reference, the encoder's pool before
its last ReLU, and bf16 on a CPU as a setting of its own."""

import dataclasses
import math

import pytest
import torch
from torch import nn
from torch.func import jvp
from torch.utils._python_dispatch import TorchDispatchMode

from mp1bench.config import TrainConfig
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, random_batch
from mp1bench.loggers import NullLogger
from mp1bench.nn.conv import TapConv1d, live_taps
from mp1bench.nn.ema import EMA
from mp1bench.nn.encoder import PointEncoder
from mp1bench.nn.tangent import missing_rules, unet_jvp
from mp1bench.nn.unet import ConditionalUnet1D
from mp1bench.policies.mp1 import MP1Config, MP1Policy
from mp1bench.profiles import resolve
from mp1bench.train import steps

SHAPES = Shapes(num_points=16, agent_pos_dim=5, action_dim=4, horizon=4, n_obs_steps=2)


def test_the_rule_takes_the_matmul_exactly_where_taps_touch_only_padding():
    assert live_taps(1, 5) == slice(2, 3) and live_taps(2, 5) == slice(1, 4)
    assert live_taps(3, 5) is None and live_taps(4, 5) is None and live_taps(64, 5) is None
    assert live_taps(1, 3) == slice(1, 2) and live_taps(2, 3) is None
    assert live_taps(1, 1) is None and live_taps(1, 4) is None  # 1x1 and even kernels: never


@pytest.mark.parametrize("length", [1, 2, 3, 4, 8])
def test_the_live_taps_conv_is_nn_conv1d_in_values_and_gradients(length):
    torch.manual_seed(0)
    fast = TapConv1d(6, 10, 5).double()
    ref = nn.Conv1d(6, 10, 5, padding=2).double()
    ref.load_state_dict(fast.state_dict())  # the same parameters and state-dict keys
    x = torch.randn(3, 6, length, dtype=torch.double, requires_grad=True)
    g = torch.randn(3, 10, length, dtype=torch.double)
    (y1,), (y2,) = [fast(x)], [ref(x)]
    torch.testing.assert_close(y1, y2, rtol=1e-12, atol=1e-12)
    grads = [torch.autograd.grad(y, (x, m.weight, m.bias), g) for y, m in ((y1, fast), (y2, ref))]
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)
    with torch.no_grad():  # the no-grad path (a copy of the live taps) agrees too
        torch.testing.assert_close(fast(x), y2, rtol=1e-12, atol=1e-12)


class Ops(TorchDispatchMode):
    """Records the names of the aten ops run under it."""

    def __init__(self) -> None:
        super().__init__()
        self.names: set[str] = set()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.names.add(func.overloadpacket.__name__)
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("length,matmul", [(1, True), (2, True), (4, False)])
def test_the_conv_takes_the_path_its_rule_picks_forward_and_backward(length, matmul):
    conv = TapConv1d(8, 8, 5)
    x = torch.randn(2, 8, length, requires_grad=True)
    for grad in (True, False):
        with torch.set_grad_enabled(grad), Ops() as ops:
            y = conv(x)
            if grad:
                y.sum().backward()
        assert ("convolution" in ops.names) != matmul, (length, grad, sorted(ops.names))


PROFILES = ("smoke", "cpu", "paper", "released")


def unet_shape(cfg: MP1Config) -> tuple:
    """The settings of an MP1 config that shape its U-Net and its time input."""
    keys = ("down_dims", "kernel_size", "n_groups", "time_embed_dim", "blocks_per_level",
            "mid_blocks", "time_combine", "time_scale")  # fmt: skip
    return tuple(tuple(v) if isinstance(v, list) else v for v in map(cfg.__dict__.get, keys))


def distinct_shapes() -> list[tuple[str, MP1Config]]:
    """Each profile's MP1 U-Net once (profiles of the same shape share a case), and the
    smallest also with MeanFlow's (t, t - r) time input."""
    seen, cases = set(), []
    for profile in PROFILES:
        cfg = resolve("mp1", "door-open", 0, profile)[1]
        if unet_shape(cfg) not in seen:
            seen.add(unet_shape(cfg))
            cases.append((profile, cfg))
    smoke = cases[0][1]
    return [*cases, ("smoke-t_delta", dataclasses.replace(smoke, time_input="t_delta"))]


@pytest.mark.parametrize("name,cfg", distinct_shapes(), ids=[c[0] for c in distinct_shapes()])
def test_the_hand_jvp_equals_torch_func_jvp_in_float64(name, cfg):
    torch.manual_seed(0)
    policy = MP1Policy(cfg, SHAPES).double()
    for m in policy.unet.modules():  # GroupNorm away from its identity init
        if isinstance(m, nn.GroupNorm):
            nn.init.normal_(m.weight, 1.0, 0.5)
            nn.init.normal_(m.bias, 0.0, 0.5)
    b, mf = 3, policy.meanflow
    z, dz = torch.randn(b, 4, 4, dtype=torch.double), torch.randn(b, 4, 4, dtype=torch.double)
    r, t = torch.rand(b, dtype=torch.double) * 0.5, 0.5 + torch.rand(b, dtype=torch.double) * 0.5
    cond = torch.randn(b, policy.encoder.out_dim, dtype=torch.double)
    with torch.no_grad():
        u0, d0 = jvp(
            lambda z_, t_, r_: policy.net(z_, mf.times(r_, t_), cond),
            (z, t, r),
            (dz, torch.ones_like(t), torch.zeros_like(r)),
        )
    u1, d1 = policy.net_jvp(z, dz, mf.times(r, t), mf.times(0 * r, 1 + 0 * t), cond)
    torch.testing.assert_close(u1, u0, rtol=1e-10, atol=1e-10 * u0.abs().max().item())
    torch.testing.assert_close(d1, d0, rtol=1e-10, atol=1e-10 * d0.abs().max().item())


def test_a_layer_without_a_tangent_rule_is_named_and_refused():
    unet = ConditionalUnet1D(4, 8, n_times=2, time_embed_dim=8, down_dims=(8, 16, 32))
    assert missing_rules(unet) == set()
    unet.mid[0].block1[2] = nn.SiLU()  # a new activation enters the U-Net
    assert missing_rules(unet) == {"SiLU"}
    z = torch.randn(2, 4, 4)
    with pytest.raises(TypeError, match="no tangent rule for SiLU"):
        unet_jvp(unet, z, z, torch.rand(2, 2), torch.ones(2, 2), torch.randn(2, 8))


VARIANTS = [
    {},
    {"cfg_form": "learned_null"},
    {"cfg_scale": 1.0},
    {"time_input": "t_delta"},
    {"share_r_equals_t": 0.0},
    {"share_r_equals_t": 1.0},
    {"dispersive": False},
]


@pytest.mark.parametrize("overrides", VARIANTS, ids=lambda v: ",".join(map(str, v.items())))
def test_the_fast_meanflow_loss_equals_the_reference_in_value_and_gradients(overrides):
    torch.manual_seed(0)
    policy = MP1Policy(MP1Config(down_dims=(8, 16, 32), **overrides), SHAPES).double()
    if policy.null_cond is not None:
        nn.init.normal_(policy.null_cond)
    x = torch.rand(16, 4, 4, dtype=torch.double) * 2 - 1
    cond = torch.randn(16, policy.encoder.out_dim, dtype=torch.double)
    results = []
    for net_jvp in (None, policy.net_jvp):  # the reference (torch.func.jvp), then by hand
        policy.meanflow.net_jvp = net_jvp
        policy.zero_grad()
        loss, logs = policy.meanflow.loss(x, cond, generator=torch.Generator().manual_seed(1))
        loss.backward()
        grads = [p.grad.clone() for p in policy.parameters() if p.grad is not None]
        results.append((loss.detach(), logs["mse"], grads))
    (l0, m0, g0), (l1, m1, g1) = results
    torch.testing.assert_close(l1, l0, rtol=1e-10, atol=0)
    torch.testing.assert_close(m1, m0, rtol=1e-10, atol=1e-14)
    assert len(g0) == len(g1)
    for a, b in zip(g0, g1):
        torch.testing.assert_close(b, a, rtol=1e-9, atol=1e-12)


def _graph(fn, seen=None):
    """Yield the autograd nodes reachable from `fn`."""
    seen = set() if seen is None else seen
    if fn is None or fn in seen:
        return
    seen.add(fn)
    yield fn
    for nxt, _ in fn.next_functions:
        yield from _graph(nxt, seen)


def test_the_encoder_pools_before_its_last_relu_with_the_same_values_and_gradients():
    """The pool's backward runs over the points it picked only (mp1bench.nn.pointpool): the
    same values bit for bit, the same gradients, duplicate points (ties) included."""
    torch.manual_seed(0)
    enc = PointEncoder(8).double()
    points = torch.randn(3, 2, 20, 3, dtype=torch.double)
    points[:, :, 10:] = points[:, :, :10]  # duplicate points tie in the max

    def plain(p):  # relu over every point, then the pool (the code before)
        return enc.projection(enc.mlp(p).amax(dim=-2))

    g = torch.randn(3, 2, 8, dtype=torch.double)
    nodes = {type(fn).__name__ for fn in _graph(enc(points).grad_fn)}
    assert any("PooledMLP" in n for n in nodes), nodes  # the pool's own backward is taken
    with torch.no_grad():  # inference: the layers themselves, the same values
        torch.testing.assert_close(enc(points), plain(points), rtol=0, atol=0)
    outs = []
    for f in (plain, enc):
        enc.zero_grad()
        y = f(points)
        y.backward(g)
        outs.append((y.detach(), [p.grad.clone() for p in enc.parameters()]))
    torch.testing.assert_close(outs[1][0], outs[0][0], rtol=1e-12, atol=1e-12)
    for a, b in zip(outs[0][1], outs[1][1]):
        torch.testing.assert_close(b, a, rtol=1e-10, atol=1e-12)


def test_bf16_trains_on_a_cpu_with_other_numbers_and_its_own_run_id():
    def two_steps(precision: str) -> list[float]:
        policy = build_policy("mp1", SHAPES, "cpu", "cpu", {"all": {"down_dims": [8, 16, 32]}})
        cfg = TrainConfig(warmup_steps=1, lr=1e-3)
        opt = steps.make_optimizer(policy, cfg)
        sched = steps.make_schedule(opt, cfg, 2)
        loop = steps.Loop(policy, opt, sched, EMA(policy), NullLogger(), precision=precision)
        batch = random_batch(SHAPES, 8, "cpu", actions=True, seed=0)
        torch.manual_seed(1)
        return [steps.train_epoch(loop, [batch], torch.device("cpu"), 0) for _ in range(2)]

    fp32, bf16 = two_steps("fp32"), two_steps("bf16")
    assert all(map(math.isfinite, bf16)) and fp32 != bf16
    assert abs(fp32[0] - bf16[0]) < 0.1 * abs(fp32[0])  # the same objective, in bfloat16
    plain = resolve("mp1", "door-open", 0, "cpu")[0]
    half = resolve("mp1", "door-open", 0, "cpu", ["precision=bf16"])[0]
    assert half.run_id != plain.run_id and half.train["precision"] == "bf16"
