"""One side of benchmarks/train_step.py: builds the four methods' policies at the cpu profile's
size in the code on PYTHONPATH and times optimiser steps on request, one thread.

Reads JSON lines {"method": M, "steps": K, "precision": P} on stdin and answers each with
{"s": seconds for K steps, "loss": the last step's loss}; answers {"ready": true} once built.
The batch is 32 windows of the demo store given as the first argument (real rendered clouds:
a step's cost depends on them, e.g. through the points the encoder's max-pool picks), with
the store's normaliser; without one, random data. Only names every version of the code has
are used (latency.build_policy, data.sampler.build_dataset, train.steps).
"""

from __future__ import annotations

import json
import sys
import time

import torch

from mp1bench.data.sampler import build_dataset
from mp1bench.data.store import read_store
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, random_batch
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.train import steps

METHODS = ("mp1", "dp3", "simple_dp3", "flowpolicy")


def main() -> None:
    torch.set_num_threads(1)
    shapes = Shapes(num_points=128, agent_pos_dim=9, action_dim=4, horizon=4, n_obs_steps=2)
    cfg = steps.TrainConfig(
        lr=3e-4, warmup_steps=100, epochs=1000, num_points=128, batch_size=32, pad_after=3
    )
    batch = random_batch(shapes, 32, "cpu", actions=True, seed=0)
    normalizer = None
    if len(sys.argv) > 1:
        dataset, normalizer = build_dataset(read_store(sys.argv[1]), cfg)
        rows = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(0))[:32]
        batch = dataset.batch(rows)
    loops = {}
    for method in METHODS:
        policy = build_policy(method, shapes, "cpu", "cpu").train()
        if normalizer is not None:
            policy.set_normalizer(normalizer)
        opt = steps.make_optimizer(policy, cfg)
        sched = steps.make_schedule(opt, cfg, 63)
        loops[method] = steps.Loop(policy, opt, sched, EMA(policy), NullLogger())
    cpu = torch.device("cpu")
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        job = json.loads(line)
        loop = loops[job["method"]]
        loop.precision = job.get("precision", "fp32")
        torch.manual_seed(0)
        start = time.perf_counter()
        loss = 0.0
        for _ in range(job["steps"]):
            loss = steps.train_epoch(loop, [batch], cpu, 0)
        print(json.dumps({"s": time.perf_counter() - start, "loss": loss}), flush=True)


if __name__ == "__main__":
    main()
