"""The precision settings: TF32 exactly under "tf32" and restored after, bf16 autocast, and
the fp32 islands (targets, losses) inside it."""

import pytest
import torch

from mp1bench.nn.precision import at_least_fp32, autocast, in_fp32, precision_flags, tf32_in_effect


@pytest.fixture
def tf32_flags():
    """The backends' TF32 flags, restored after the test."""
    before = tf32_in_effect()
    yield before
    switches = (torch.backends.cuda.matmul, torch.backends.cudnn.conv, torch.backends.cudnn.rnn)
    for switch, value in zip(switches, before.values()):
        switch.fp32_precision = value


@pytest.mark.parametrize(
    "precision, inside", [("tf32", "tf32"), ("fp32", "ieee"), ("bf16", "ieee")]
)
def test_tf32_is_set_from_the_setting_and_restored_after(precision, inside, tf32_flags):
    torch.backends.cudnn.conv.fp32_precision = "tf32"  # torch's default for convolutions
    before = tf32_in_effect()
    with pytest.raises(RuntimeError, match="in the block"), precision_flags(precision):
        assert tf32_in_effect() == dict.fromkeys(("matmul", "conv", "rnn"), inside)
        raise RuntimeError("in the block")  # restored even when the block fails
    assert tf32_in_effect() == before


def test_an_unknown_precision_is_refused(tf32_flags):
    with pytest.raises(ValueError, match="unknown precision 'fp16'"), precision_flags("fp16"):
        pass
    assert tf32_in_effect() == tf32_flags


def test_bf16_autocasts_the_net_and_in_fp32_keeps_the_loss_in_fp32():
    a = torch.randn(4, 4)
    with autocast("fp32", torch.device("cpu")):
        assert (a @ a).dtype == torch.float32
    with autocast("bf16", torch.device("cpu")):
        out = a @ a
        assert out.dtype == torch.bfloat16
        with in_fp32(out):
            assert (a @ a).dtype == torch.float32
    with in_fp32(a):  # outside autocast: nothing to undo
        assert (a @ a).dtype == torch.float32


def test_at_least_fp32_upcasts_half_types_only():
    assert at_least_fp32(torch.ones(2, dtype=torch.bfloat16)).dtype == torch.float32
    assert at_least_fp32(torch.ones(2, dtype=torch.float16)).dtype == torch.float32
    x = torch.ones(2, dtype=torch.float64)
    assert at_least_fp32(x) is x
