"""The dispersive loss: hand-computed values, finiteness on collapsed features, and its push."""

import math

import pytest
import torch

from mp1bench.nn.dispersive import dispersive_loss

Z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [1.0, 1.0]], dtype=torch.float64)


def hand_value(scale_by_max: bool, tau: float) -> float:
    d = [[sum((a - b) ** 2 for a, b in zip(zi, zj)) for zj in Z.tolist()] for zi in Z.tolist()]
    m = max(max(row) for row in d) if scale_by_max else 1.0
    return math.log(sum(math.exp(-x / m / tau) for row in d for x in row) / 16)


@pytest.mark.parametrize("scale", ["batch_max", "batch_max_detached", "none"])
@pytest.mark.parametrize("tau", [1.0, 0.5])
def test_equals_hand_computed_value(scale, tau):
    got = dispersive_loss(Z, tau=tau, scale=scale).item()
    assert got == pytest.approx(hand_value(scale != "none", tau), abs=1e-12)


@pytest.mark.parametrize("scale", ["batch_max", "batch_max_detached", "none"])
def test_finite_with_gradient_when_features_collapse(scale):
    z = torch.ones(8, 3, 5, requires_grad=True)
    loss = dispersive_loss(z, scale=scale)
    loss.backward()
    assert torch.isfinite(loss) and loss.item() == pytest.approx(0.0)
    assert torch.isfinite(z.grad).all()


def mean_pairwise(z: torch.Tensor) -> float:
    return torch.pdist(z.flatten(1)).mean().item()


@pytest.mark.parametrize("scale", ["batch_max", "none"])
def test_gradient_step_spreads_features(scale):
    z = (torch.randn(16, 4, generator=torch.Generator().manual_seed(0)) * 0.3).requires_grad_()
    before = mean_pairwise(z.detach())
    dispersive_loss(z, scale=scale).backward()
    with torch.no_grad():
        z -= 0.5 * z.grad
    assert mean_pairwise(z.detach()) > before


def test_unscaled_form_underflows_on_wide_features():
    """The reason for the released scaling: on wide features the paper's form sits at -log B."""
    z = torch.randn(32, 2048, generator=torch.Generator().manual_seed(0), requires_grad=True)
    loss = dispersive_loss(z, scale="none")
    loss.backward()
    assert loss.item() == pytest.approx(-math.log(32), abs=1e-6)
    assert z.grad.abs().max() < 1e-12
    assert dispersive_loss(z, scale="batch_max").item() > -math.log(32) + 0.1
