"""Random states restore across GPU counts and between CPU and GPU (GPUs mocked)."""

import pytest
import torch

from mp1bench import rng


@pytest.fixture
def gpus(monkeypatch):
    """Return set_gpus(n): torch.cuda reports n GPUs; restored states land in `restored`."""
    restored = []

    def set_gpus(n):
        monkeypatch.setattr(torch.cuda, "is_available", lambda: n > 0)
        monkeypatch.setattr(torch.cuda, "device_count", lambda: n)
        monkeypatch.setattr(torch.cuda, "is_initialized", lambda: False)
        restored.clear()
        return restored

    monkeypatch.setattr(torch.cuda, "set_rng_state", lambda s, d: restored.append((d, s)))
    return set_gpus


def states(n):
    return [torch.full((16,), i, dtype=torch.uint8) for i in range(n)]


def test_a_checkpoint_of_more_gpus_restores_on_fewer(gpus):
    restored = gpus(1)
    rng.set_rng_states({**rng.rng_states(), "cuda_rng": states(4)})
    assert [d for d, _ in restored] == [0]
    assert torch.equal(restored[0][1], states(4)[0])


def test_a_checkpoint_of_fewer_gpus_leaves_the_others_seeded(gpus):
    restored = gpus(4)
    rng.set_rng_states({**rng.rng_states(), "cuda_rng": states(2)})
    assert [d for d, _ in restored] == [0, 1]


def test_cpu_and_gpu_checkpoints_cross_over(gpus):
    restored = gpus(2)
    rng.set_rng_states(rng.rng_states())  # made on a CPU, resumed on a GPU: CUDA untouched
    assert restored == []
    restored = gpus(0)
    rng.set_rng_states({**rng.rng_states(), "cuda_rng": states(2)})  # GPU -> CPU: ignored
    assert restored == []
