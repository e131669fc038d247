"""Where a cpu-profile training step goes, per method: data, encoder, the objective's parts
(MP1: CFG reference, JVP, dispersive term; DP3: the U-Net forward), backward, optimiser, EMA.

Times each stage with wall clocks around wrapped calls (CPU execution is synchronous), one
thread, on real door-open windows at the cpu profile's sizes; median over `--steps` steps.

    python benchmarks/train_profile.py [--methods mp1 dp3] [--steps 20]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np
import torch

from mp1bench.nn.ema import EMA
from mp1bench.profiles import resolve
from mp1bench.train import Trainer, make_optimizer

TIMES: dict[str, list[float]] = defaultdict(list)


@contextmanager
def timed(name: str):
    start = time.perf_counter()
    yield
    TIMES[name].append(time.perf_counter() - start)


def wrap(obj, attr: str, name: str) -> None:
    """Time every call of obj.attr under `name` (a method or a module function)."""
    fn = getattr(obj, attr)

    def timed_fn(*args, **kwargs):
        with timed(name):
            return fn(*args, **kwargs)

    setattr(obj, attr, timed_fn)


def profile(method: str, steps: int, data: str | None) -> dict[str, float]:
    import mp1bench.policies.mp1 as mp1mod

    spec = resolve(method, "door-open", 0, "cpu")[0]
    trainer = Trainer(spec, data=data, progress=False)
    policy = trainer._setup()
    cfg = trainer.cfg
    opt = make_optimizer(policy, cfg)
    ema = EMA(policy)
    wrap(policy, "encode", "encoder")
    if method == "mp1":
        wrap(policy.meanflow, "u", "cfg reference (no grad)")
        wrap(mp1mod, "meanflow_target", "jvp (u and du/dt)")
        wrap(mp1mod, "dispersive_loss", "dispersive")
    else:
        wrap(policy, "net", "unet forward")
    TIMES.clear()
    loader = iter(())
    epoch = 0
    for _ in range(steps + 3):
        with timed("data"):
            batch = next(loader, None)
            if batch is None:
                loader = iter(trainer._loader(epoch))
                epoch += 1
                batch = next(loader)
        with timed("loss (all)"):
            loss, logs = policy.compute_loss(batch)
        with timed("backward"):
            opt.zero_grad(set_to_none=True)
            loss.backward()
        with timed("optimiser"):
            opt.step()
        with timed("ema"):
            ema.update(policy)
        with timed("logging (host reads)"):
            {k: float(v) for k, v in logs.items()}
    return {k: float(np.median(v[3:])) * 1e3 for k, v in TIMES.items() if len(v) > 3}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["mp1", "dp3"])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--data", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for method in args.methods:
        ms = profile(method, args.steps, args.data)
        total = sum(
            v
            for k, v in ms.items()
            if k in ("data", "loss (all)", "backward", "optimiser", "ema", "logging (host reads)")
        )
        print(f"{method}: {total:.1f} ms per step (median of {args.steps}, one thread)")
        for name, v in ms.items():
            print(f"  {name:26s} {v:7.1f} ms  {100 * v / total:5.1f}%")


if __name__ == "__main__":
    main()
