"""Local workers' GPUs: the visible ones read from CUDA_VISIBLE_DEVICES or torch, dealt out in
turn, each worker pinned to its own."""

import os
import queue

import torch

from mp1bench.runner import gpus


def test_local_workers_are_spread_over_the_visible_gpus(monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "4,6")
    assert gpus.visible_gpus() == ["4", "6"]
    assert gpus.deal(3, gpus.visible_gpus()) == ["4", "6", "4"]
    assert gpus.deal(2, []) == [None, None]
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert gpus.visible_gpus() == ["0", "1"]
    slots = queue.Queue()
    slots.put("1")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")  # restored after the test
    gpus.pin_worker(slots)  # what each pool worker runs first
    assert os.environ["CUDA_VISIBLE_DEVICES"] == "1"


def test_hidden_gpus_and_blanks_are_no_gpus_and_a_worker_without_one_is_left_alone(monkeypatch):
    for listed in ("-1", "", " , ", "-1,0"):  # CUDA stops at the first invalid entry
        monkeypatch.setenv("CUDA_VISIBLE_DEVICES", listed)
        assert gpus.visible_gpus() == [], listed
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "GPU-1a2b, GPU-3c4d")  # UUIDs, spaced
    assert gpus.visible_gpus() == ["GPU-1a2b", "GPU-3c4d"]
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "2,-1,3")
    assert gpus.visible_gpus() == ["2"]
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert gpus.visible_gpus() == []
    slots = queue.Queue()
    slots.put(None)
    gpus.pin_worker(slots)
    assert "CUDA_VISIBLE_DEVICES" not in os.environ
