"""What a GPU run depends on, checked on the CPU: the four policies run on the `meta` device
with no tensor made on the wrong one, a training step reads nothing back from the device,
the precision setting sets TF32 and autocast explicitly, checkpoints hold CPU tensors."""

import pytest
import torch
from torch.overrides import TorchFunctionMode
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten

from mp1bench.config import TrainConfig
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, random_batch
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.nn.precision import tf32_in_effect
from mp1bench.profiles import resolve
from mp1bench.train import steps

METHODS = ["mp1", "dp3", "simple_dp3", "flowpolicy"]
SHAPES = Shapes(
    num_points=32, agent_pos_dim=4, action_dim=4, horizon=4, n_obs_steps=2, n_action_steps=3
)
TINY = {"all": {"down_dims": [8, 16, 32]}, "simple_dp3": {"down_dims": [8, 16, 32]}}


class CPUTensors(TorchDispatchMode):
    """Records (op, shape) of every op output on the CPU."""

    def __init__(self) -> None:
        super().__init__()
        self.made: list[tuple[str, tuple[int, ...]]] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        for t in tree_flatten(out)[0]:
            if isinstance(t, torch.Tensor) and t.device.type == "cpu":
                self.made.append((str(func), tuple(t.shape)))
        return out


class HostReads(TorchFunctionMode):
    """Counts the calls that read a tensor back to the host (a sync on a GPU)."""

    READS = {"__float__", "__int__", "__bool__", "__index__", "item", "tolist", "cpu", "numpy"}

    def __init__(self) -> None:
        super().__init__()
        self.reads: list[str] = []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        name = getattr(func, "__name__", "")
        if name in self.READS:
            self.reads.append(name)
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("method", METHODS)
def test_loss_prediction_ema_and_dispersive_term_on_the_meta_device(method):
    policy = build_policy(method, SHAPES, "cpu", "meta", TINY).train()
    batch = random_batch(SHAPES, 4, "meta", actions=True)
    ema = EMA(policy)
    with CPUTensors() as train_mode:  # loss (MP1's: with its dispersive term), backward, EMA
        loss, logs = policy.compute_loss(batch)
        loss.backward()
        ema.update(policy)
    assert loss.device.type == "meta" and all(v.device.type == "meta" for v in logs.values())
    assert [m for m in train_mode.made if m[1]] == []  # at most host scalars
    if method == "mp1":
        assert "loss_dispersive" in logs
    policy.eval()
    obs = {k: v for k, v in batch.items() if k != "action"}
    with CPUTensors() as act_mode, torch.inference_mode():
        action = policy.predict_action(obs)
    assert action.device.type == "meta" and action.shape == (4, 3, 4)
    # only a DDIM schedule's timestep list lives on the host (its entries index it)
    assert all(len(shape) <= 1 and sum(shape) <= 100 for _, shape in act_mode.made)


class Recorder:
    """A logger that keeps what it is given."""

    def __init__(self) -> None:
        self.lines: list[tuple[int, dict]] = []

    def log_train(self, step, logs):
        self.lines.append((step, logs))

    def log_eval(self, step, record):
        pass

    def close(self):
        pass


def loop_of(method, logger, precision="fp32"):
    policy = build_policy(method, SHAPES, "cpu", "cpu", TINY)
    cfg = TrainConfig(warmup_steps=1)
    opt = steps.make_optimizer(policy, cfg)
    sched = steps.make_schedule(opt, cfg, 6)
    return steps.Loop(policy, opt, sched, EMA(policy), logger, precision=precision)


def batches(n=6):
    return [random_batch(SHAPES, 4, "cpu", actions=True, seed=i) for i in range(n)]


@pytest.mark.parametrize("method", METHODS)
def test_a_training_step_reads_nothing_back_from_the_device(method, monkeypatch):
    loop = loop_of(method, NullLogger())
    with HostReads() as mode:
        steps.train_epoch(loop, batches(), torch.device("cpu"), 0)
    assert mode.reads == ["cpu", "numpy"]  # the epoch's losses, once, at its end
    logger = Recorder()
    loop = loop_of(method, logger)
    monkeypatch.setattr(steps, "LOG_EVERY", 3)
    with HostReads() as mode:
        steps.train_epoch(loop, batches(), torch.device("cpu"), 0)
    assert mode.reads.count("tolist") == 2  # one read per logging interval of 3 steps
    assert len([r for r in mode.reads if r != "tolist"]) == 2
    assert [s for s, _ in logger.lines] == [1, 2, 3, 4, 5, 6]
    assert all(isinstance(v, float) for _, logs in logger.lines for v in logs.values())


@pytest.fixture
def torch_defaults():
    """TF32 flags as torch sets them by default on a GPU build (cuDNN convolutions: TF32)."""
    switches = [torch.backends.cuda.matmul, torch.backends.cudnn.conv, torch.backends.cudnn.rnn]
    saved = [s.fp32_precision for s in switches]
    for switch, value in zip(switches, ["none", "tf32", "tf32"]):
        switch.fp32_precision = value
    yield
    for switch, value in zip(switches, saved):
        switch.fp32_precision = value


@pytest.mark.parametrize("precision, tf32", [("fp32", "ieee"), ("tf32", "tf32"), ("bf16", "ieee")])
def test_tf32_is_on_exactly_when_asked(precision, tf32, monkeypatch, torch_defaults):
    loop = loop_of("dp3", NullLogger(), precision)
    seen = []
    real = loop.policy.compute_loss

    def compute_loss(batch):
        seen.append(tf32_in_effect())
        return real(batch)

    monkeypatch.setattr(loop.policy, "compute_loss", compute_loss)
    steps.train_epoch(loop, batches(1), torch.device("cpu"), 0)
    assert seen == [{"matmul": tf32, "conv": tf32, "rnn": tf32}]
    assert torch.backends.cudnn.conv.fp32_precision == "tf32"  # restored after


@pytest.mark.parametrize("method", ["dp3", "flowpolicy"])
def test_bf16_runs_the_net_in_bf16_and_the_loss_in_fp32(method, monkeypatch):
    loop = loop_of(method, NullLogger(), "bf16")
    inner, losses = [], []
    loop.policy.unet.final.register_forward_hook(lambda m, i, o: inner.append(o.dtype))
    real = loop.policy.compute_loss
    monkeypatch.setattr(loop.policy, "compute_loss", lambda b: losses.append(real(b)) or losses[-1])
    steps.train_epoch(loop, batches(1), torch.device("cpu"), 0)
    assert torch.bfloat16 in inner and losses[0][0].dtype == torch.float32


def test_the_meanflow_target_and_loss_of_a_bf16_net_are_fp32():
    from mp1bench.policies.mp1 import adaptive_loss, meanflow_target

    w = torch.randn(4, 4)

    def u_fn(z, r, t):  # a net that computes in bf16, as under autocast
        return (z.bfloat16() @ w.bfloat16()) * t.bfloat16()[:, None], [z.bfloat16()]

    z, v = torch.randn(3, 4), torch.randn(3, 4)
    r, t = torch.zeros(3), torch.full((3,), 0.5)
    u, target, _ = meanflow_target(u_fn, z, r, t, v)
    assert u.dtype == target.dtype == torch.float32
    assert adaptive_loss(u, target, 0.5, 1e-3).dtype == torch.float32


def test_precision_is_in_the_run_id_only_when_not_fp32():
    default = resolve("mp1", "door-open", 0, "cpu")[0]
    assert "precision" not in default.train  # the committed runs keep their ids
    assert resolve("mp1", "door-open", 0, "cpu", ["precision=fp32"])[0] == default
    bf16 = resolve("mp1", "door-open", 0, "cpu", ["precision=bf16"])[0]
    assert bf16.train["precision"] == "bf16" and bf16.run_id != default.run_id


def test_checkpoints_hold_cpu_tensors(monkeypatch):
    loop = loop_of("dp3", NullLogger())
    moved = []
    monkeypatch.setattr(torch.Tensor, "cpu", lambda t: moved.append(t.shape) or t.clone())
    ckpt = loop.checkpoint(0)
    n_tensors = sum(isinstance(t, torch.Tensor) for t in tree_flatten(ckpt)[0])
    assert len(moved) == n_tensors > 0
