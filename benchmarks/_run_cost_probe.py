"""Measurements for benchmarks/run_cost.py, run by one code version (the one on PYTHONPATH).

Written against the API both the starting commit and the current code have; prints one JSON
object. Not meant to be run by hand: `python benchmarks/run_cost.py` runs it for each version.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch


def trainer_for(method: str, task: str, data: str, results: str):
    from mp1bench.profiles import resolve
    from mp1bench.train import Trainer

    spec = resolve(method, task, 0, "cpu")[0]
    return Trainer(spec, results=results, data=data, progress=False)


def eval_modes(trainer, policy, episodes: int) -> dict[str, tuple[float, list]]:
    """Return {mode: (seconds, per-episode success)} of this version's evaluation modes."""
    import mp1bench.evaluate as ev

    evaluator = getattr(trainer, "evaluator", trainer)  # later versions: a RunEvaluator
    seeds = (evaluator.seeds if hasattr(evaluator, "seeds") else trainer._seeds)(range(episodes))
    make_env = getattr(evaluator, "make_env", None) or trainer._make_env
    out = {}
    if not hasattr(ev, "episode_generator"):  # the starting commit: its own evaluation
        env = trainer.suite.make_env(trainer.spec.task, seeds[0], trainer.cfg.num_points)
        start = time.perf_counter()
        rec = trainer._evaluate(policy, env, seeds)
        out["old"] = (time.perf_counter() - start, rec["success"])
        env.close()
        return out
    cfg, rule = trainer.cfg, evaluator.info.success_rule
    env = make_env(seeds[0])
    modes = {"sequential": (False, False), "early_stop": (True, True)}
    for name, (stop, skip) in modes.items():
        env.can_skip_observe = skip
        start = time.perf_counter()
        res = ev.rollout(env, policy.act, seeds, cfg.n_obs_steps, rule, early_stop=stop)
        out[name] = (time.perf_counter() - start, res.success)
    env.close()
    envs = [make_env(s) for s in seeds]
    start = time.perf_counter()
    res = ev.rollout(envs, policy.act, seeds, cfg.n_obs_steps, rule)
    out[f"batched_{len(envs)}"] = (time.perf_counter() - start, res.success)
    for e in envs:
        e.close()
    return out


def train_epochs(trainer, epochs: int) -> tuple[list[float], list[float], int, tuple]:
    """Return (seconds per epoch, mean loss per epoch, steps per epoch, (loss, gradient norm)
    of the first batch at the initial weights) of this version's loop."""
    from diffusers.optimization import get_cosine_schedule_with_warmup

    from mp1bench.nn.ema import EMA

    cfg = trainer.cfg
    policy = trainer._setup()
    import mp1bench.train as train_mod

    if hasattr(train_mod, "make_optimizer"):  # this version's optimiser, as its Trainer builds it
        opt = train_mod.make_optimizer(policy, cfg)
    else:
        opt = torch.optim.AdamW(
            policy.parameters(), lr=cfg.lr, betas=tuple(cfg.betas), weight_decay=cfg.weight_decay
        )
    spe = math.ceil(len(trainer.dataset) / cfg.batch_size)
    sched = get_cosine_schedule_with_warmup(opt, cfg.warmup_steps, (cfg.epochs + 1) * spe)
    ema = EMA(policy, cfg.ema_power, cfg.ema_max)
    torch.manual_seed(123)  # the same batch, weights and draws in both versions
    first, _ = policy.compute_loss(next(iter(trainer._loader(0))))
    grads = torch.autograd.grad(first, [p for p in policy.parameters() if p.requires_grad])
    check = (float(first), float(torch.sqrt(sum(g.pow(2).sum() for g in grads))))
    seconds, losses, step = [], [], 0
    for epoch in range(epochs):
        start = time.perf_counter()
        if hasattr(train_mod, "steps"):  # later versions: the loop's steps as functions
            from mp1bench.loggers import NullLogger
            from mp1bench.train.steps import Loop, train_epoch

            loop = Loop(policy, opt, sched, ema, NullLogger(), step=step)
            loss = train_epoch(loop, trainer._loader(epoch), trainer.device, epoch)
            step = loop.step
        elif hasattr(trainer, "_train_epoch"):
            from mp1bench.loggers import NullLogger

            loss, step = trainer._train_epoch(policy, opt, sched, ema, NullLogger(), epoch, step)
        else:  # the starting commit's inner loop, as its Trainer._train runs it
            values = []
            for batch in trainer._loader(epoch):
                out, _logs = policy.compute_loss(batch)
                if not torch.isfinite(out):
                    raise RuntimeError("non-finite loss")
                opt.zero_grad(set_to_none=True)
                out.backward()
                opt.step()
                sched.step()
                ema.update(policy)
                step += 1
                values.append(out.item())
            loss = float(np.mean(values))
        seconds.append(time.perf_counter() - start)
        losses.append(loss)
    return seconds, losses, spe, check


def main() -> None:
    args = json.loads(sys.argv[1])
    torch.set_num_threads(1)
    out: dict = {"eval": {}, "train": {}}
    for method, weights in args["weights"].items():
        trainer = trainer_for(method, args["task"], args["data"], args["scratch"])
        policy = trainer._setup()
        state = torch.load(Path(weights), map_location="cpu", weights_only=True)["ema"]
        policy.load_state_dict(state)
        policy.eval()
        reps = [eval_modes(trainer, policy, args["episodes"]) for _ in range(args["reps"])]
        out["eval"][method] = {
            mode: {
                "seconds": [r[mode][0] for r in reps],
                "success": [bool(s) for s in reps[0][mode][1]],
            }
            for mode in reps[0]
        }
    for method in args["train_methods"]:
        trainer = trainer_for(method, args["task"], args["data"], args["scratch"])
        sec, loss, spe, check = train_epochs(trainer, args["reps"])
        out["train"][method] = {
            "epoch_seconds": sec,
            "epoch_loss": loss,
            "steps_per_epoch": spe,
            "first_loss": check[0],
            "first_grad_norm": check[1],
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
