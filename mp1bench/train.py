"""The one training loop for every policy: AdamW, cosine schedule with warm-up, EMA weights for
every evaluation, periodic evaluation, atomic checkpoints, resume, and failure records."""

from __future__ import annotations

import logging
import math
import platform
import random
import signal
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from mp1bench import registry
from mp1bench.config import RunSpec, TrainConfig, apply_overrides, to_dict
from mp1bench.errors import UserError
from mp1bench.loggers import NullLogger, make_logger
from mp1bench.nn.ema import EMA
from mp1bench.nn.normalizer import MinMaxNormalizer
from mp1bench.policy import Shapes
from mp1bench.store import RunDir, append_jsonl, read_json, read_jsonl, write_json, write_jsonl

log = logging.getLogger(__name__)


class NonFiniteLoss(RuntimeError):
    """The loss became NaN or infinite; the run stops with error.json."""


class Preempted(RuntimeError):
    """A signal (SIGTERM, SIGUSR2) asked the run to stop; a checkpoint was written."""


def eval_epochs(cfg: TrainConfig) -> list[int]:
    """Return the epochs evaluated: 0, eval_every, 2 eval_every, ..., and with `eval_last`
    the last one too.

    Epoch indices run from 0 to `cfg.epochs` inclusive: epochs=1000 evaluates 0, 200, ...,
    1000 (six evaluations at paper scale); the released code's loop (epochs=1004, eval_last
    off) evaluates the same six epochs and trains four more.
    """
    every = max(1, cfg.eval_every)
    epochs = set(range(0, cfg.epochs + 1, every))
    return sorted(epochs | {cfg.epochs} if cfg.eval_last else epochs)


def choose_device(name: str) -> torch.device:
    """Return the torch device for "auto", "cpu" or "cuda" (UserError if CUDA is absent)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("device=cuda asked for, but torch sees no CUDA device")
    return torch.device(name)


def configs_of(spec: RunSpec, runtime: list[str] | None = None) -> tuple[Any, TrainConfig]:
    """Return (policy config, train config) rebuilt from a spec; `runtime` holds inference-only
    overrides (e.g. `device=cuda`, `nfe=2`) that are not part of the spec."""
    from mp1bench.profiles import split_overrides

    cls = registry.get_policy_class(spec.method)
    train_rt, policy_rt = split_overrides(list(runtime or []), cls)
    pcfg = apply_overrides(cls.config_class(), dict(spec.policy), what=f"policy {spec.method}")
    tcfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
    return apply_overrides(pcfg, policy_rt), apply_overrides(tcfg, train_rt)


@contextmanager
def stop_signals() -> Iterator[dict[str, int]]:
    """Record SIGTERM / SIGUSR2 / SIGINT in the yielded dict instead of dying (main thread
    only; the run checkpoints at the end of its epoch and stops); on
    leaving, a recorded signal is passed to the handler that was installed before (submitit's
    requeue handler, for instance)."""
    flag: dict[str, Any] = {}
    handled = (signal.SIGTERM, signal.SIGUSR2, signal.SIGINT)
    old: dict[int, Any] = {}
    try:
        for sig in handled:
            old[sig] = signal.signal(sig, lambda s, _f: flag.__setitem__("signal", s))
    except ValueError:  # not the main thread: signals stay as they are
        pass
    try:
        yield flag
        if "signal" in flag:  # hand the signal on (submitit requeues from our checkpoint)
            previous = old.get(flag["signal"])
            if callable(previous):
                previous(flag["signal"], None)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def rng_states() -> dict[str, Any]:
    """Return every global random state the training loop draws from (torch CPU and CUDA,
    numpy, Python) as checkpointable values (tensors, lists, ints)."""
    np_state = np.random.get_state()
    out = {
        "rng": torch.get_rng_state(),
        "np_rng": [np_state[0], np_state[1].tolist(), *map(float, np_state[2:])],
        "py_rng": list(random.getstate()),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        out["cuda_rng"] = torch.cuda.get_rng_state_all()
    return out


def set_rng_states(ckpt: dict[str, Any]) -> None:
    """Restore the random states saved by `rng_states` (older checkpoints: torch's only)."""
    torch.set_rng_state(ckpt["rng"])
    if "np_rng" in ckpt:
        name, keys, pos, has_gauss, cached = ckpt["np_rng"]
        np.random.set_state(
            (name, np.asarray(keys, dtype=np.uint32), int(pos), int(has_gauss), cached)
        )
    if "py_rng" in ckpt:
        version, state, gauss = ckpt["py_rng"]
        random.setstate((version, tuple(state), gauss))
    if "cuda_rng" in ckpt and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(ckpt["cuda_rng"])


@contextmanager
def isolated_rng() -> Iterator[None]:
    """Run the block with the global random states saved and restored around it."""
    saved = rng_states()
    try:
        yield
    finally:
        set_rng_states(saved)


def _floats(logs: dict[str, Any]) -> dict[str, float]:
    """Return log values as Python floats (0-d tensors are read from the device here)."""
    return {k: float(v) for k, v in logs.items()}


def _where() -> dict[str, Any]:
    import os

    info = {
        "host": platform.node(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }
    for key in ("SLURM_JOB_ID", "SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID"):
        if key in os.environ:
            info[key.lower()] = os.environ[key]
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name()
    return info


def make_optimizer(policy: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Return AdamW over the policy's parameters; `fused_optimizer` uses torch's fused kernel
    (one pass per step: 4x faster than the per-parameter loop on CPU, equal to rounding)."""
    impl = {"fused": True} if cfg.fused_optimizer else {"foreach": False}
    return torch.optim.AdamW(
        policy.parameters(),
        lr=cfg.lr,
        betas=tuple(cfg.betas),
        weight_decay=cfg.weight_decay,
        **impl,
    )


def build_dataset(store: Any, cfg: TrainConfig) -> tuple[Any, MinMaxNormalizer]:
    """Return (training windows, normaliser) of a demo store: the windows of the episodes left
    after the `val_ratio` split (DP3's seeded split), padded `pad_after` steps past each end;
    the normaliser fit on every episode, held-out ones included (as DP3's and MP1's release)."""
    from mp1bench.data.sampler import WindowDataset, fit_arrays, split_episodes

    train_episodes, _ = split_episodes(store.n_episodes, cfg.val_ratio)
    dataset = WindowDataset(
        store,
        cfg.horizon,
        cfg.n_obs_steps,
        cfg.n_action_steps,
        episodes=train_episodes,
        pad_after=cfg.pad_after_steps,
    )
    return dataset, MinMaxNormalizer.fit(fit_arrays(store))


class Trainer:
    """Trains one run spec end to end in its run folder (re-entrant: resumes from it)."""

    def __init__(
        self,
        spec: RunSpec,
        results: str | Path | None = None,
        data: str | Path | None = None,
        runtime: list[str] | None = None,
        progress: bool = True,
    ) -> None:
        self.spec = spec
        self.run = RunDir.of(spec.run_id, results)
        self.data = data
        self.progress = progress
        self.pcfg, self.cfg = configs_of(spec, runtime)
        self.device = choose_device(self.cfg.device)

    def __call__(self) -> dict[str, Any]:
        """Run (or resume, or return the finished summary of) the spec; returns summary.json."""
        if self.run.done:
            return read_json(self.run.summary)
        self._write_spec()
        self.run.error.unlink(missing_ok=True)
        append_jsonl(self.run.where, {**_where(), "time": datetime.now(UTC).isoformat()})
        try:
            return self._train()
        except (Preempted, KeyboardInterrupt, SystemExit):  # submitit requeues via sys.exit
            raise
        except BaseException as exc:
            record = {
                "run_id": self.spec.run_id,
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(),
                "time": datetime.now(UTC).isoformat(),
                "where": _where(),
            }
            try:
                write_json(self.run.error, record)
            except OSError as write_exc:  # a full disk or read-only folder: keep the cause
                log.warning("could not write %s: %s", self.run.error, write_exc)
            raise

    def reevaluate(self, name: str) -> dict[str, Any]:
        """Evaluate the finished run's EMA weights under this trainer's runtime settings (NFE,
        DDIM steps) and append the record to evals/<name>.jsonl; an existing record (a run
        evaluates its experiments' variants when it finishes training) is returned instead.
        Raises UserError if the run has not finished or its weights are not on this machine."""
        done = read_jsonl(self.run.extra_evals / f"{name}.jsonl")
        if done:
            return done[0]
        rec = {**self.evaluate_final(), "name": name, "epoch": self.cfg.epochs}
        append_jsonl(self.run.extra_evals / f"{name}.jsonl", rec)
        return rec

    def _evaluate_variants(self, model: Any) -> list[str]:
        """Evaluate the EMA weights in memory under every inference-only variant of the
        built-in experiments that hold this spec (runner.runtime_variants), writing
        evals/<variant>.jsonl for each one not yet recorded; return the variant names. A
        variant whose settings are the run's own takes the final evaluation's record (the same
        weights, settings and per-episode seeds give the same record)."""
        from mp1bench.runner import runtime_variants

        variants = runtime_variants(self.spec)
        final = [r for r in self.run.read_evals() if r["epoch"] == self.cfg.epochs]
        for name, runtime in variants.items():
            path = self.run.extra_evals / f"{name}.jsonl"
            if read_jsonl(path):
                continue
            pcfg, cfg = configs_of(self.spec, list(runtime))
            if final and to_dict(pcfg) == to_dict(self.pcfg) and to_dict(cfg) == to_dict(self.cfg):
                rec = {**final[0], "reused": "final evaluation"}
            else:
                rec = self._evaluate_as(model, pcfg, cfg)
            append_jsonl(path, {**rec, "name": name, "epoch": self.cfg.epochs})
        return list(variants)

    def _evaluate_as(self, model: Any, pcfg: Any, cfg: TrainConfig) -> dict[str, Any]:
        """Return the evaluation record of `model`'s weights in a policy built with `pcfg`
        and evaluated under `cfg` (inference-only settings of a variant)."""
        policy = type(model)(pcfg, model.shapes)
        policy.load_state_dict(model.state_dict())
        policy.to(self.device)
        own = self.pcfg, self.cfg
        self.pcfg, self.cfg = pcfg, cfg
        envs = self._make_envs(self._seeds()[0])
        try:
            return self._evaluate(policy, envs)
        finally:
            self.pcfg, self.cfg = own
            for env in envs:
                env.close()

    def evaluate_final(self, episodes: range | None = None) -> dict[str, Any]:
        """Return the evaluation record of the finished run's EMA weights on evaluation
        episodes `episodes` (default: the run's own, 0 .. eval_episodes - 1; other ranges
        draw other, still odd, env seeds). Nothing is written. Raises UserError if the run
        has not finished."""
        final = self.run.final
        if not self.run.done:
            raise UserError(f"run {self.spec.run_id} has not finished; train it first")
        if not final.exists():
            raise UserError(
                f"run {self.spec.run_id} finished elsewhere: its weights {final} are not here"
            )
        policy = self._setup()
        policy.load_state_dict(self.run.load_weights()["ema"])
        seeds = self._seeds(episodes)
        envs = self._make_envs(seeds[0])
        try:
            return self._evaluate(policy, envs, seeds)
        finally:
            for env in envs:
                env.close()

    def _write_spec(self) -> None:
        spec = to_dict(self.spec)
        if self.run.spec.exists():
            if read_json(self.run.spec).get("spec") != spec:
                raise UserError(f"{self.run.spec} holds another spec; the run folder is corrupt")
            return
        write_json(self.run.spec, {"run_id": self.spec.run_id, "spec": spec})

    def _setup(self):
        from mp1bench.data.demos import generate_demos
        from mp1bench.data.store import check_store, read_store

        cfg, spec = self.cfg, self.spec
        if cfg.num_threads > 0:
            torch.set_num_threads(cfg.num_threads)
        self.suite, self.info = registry.find_task(spec.task)
        store_path = generate_demos(
            spec.task, cfg.n_demos, cfg.num_points, cfg.demo_seed, self.data, self.progress
        )
        store = read_store(store_path)
        check_store(store, cfg.num_points, self.info.agent_pos_dim, self.info.action_dim)
        self.demo_digest = store.digest()
        self.dataset, normalizer = build_dataset(store, cfg)
        shapes = Shapes(
            num_points=cfg.num_points,
            agent_pos_dim=store.arrays["agent_pos"].shape[-1],
            action_dim=store.arrays["action"].shape[-1],
            horizon=cfg.horizon,
            n_obs_steps=cfg.n_obs_steps,
            n_action_steps=cfg.n_action_steps,
        )
        torch.manual_seed(spec.seed)
        np.random.seed(spec.seed)
        cls = registry.get_policy_class(spec.method)
        policy = cls(self.pcfg, shapes)
        policy.set_normalizer(normalizer)
        return policy.to(self.device)

    def _loader(self, epoch: int) -> Iterator[dict[str, torch.Tensor]]:
        """Return the epoch's shuffled batches (the order DataLoader(shuffle=True) gives)."""
        gen = torch.Generator().manual_seed(self.spec.seed * 100_003 + epoch)
        return self.dataset.epoch(self.cfg.batch_size, gen)

    def _train(self) -> dict[str, Any]:
        from diffusers.optimization import get_cosine_schedule_with_warmup

        cfg, spec = self.cfg, self.spec
        policy = self._setup()
        opt = make_optimizer(policy, cfg)
        steps_per_epoch = math.ceil(len(self.dataset) / cfg.batch_size)
        sched_epochs = cfg.schedule_epochs or (cfg.epochs + 1)
        sched = get_cosine_schedule_with_warmup(
            opt, cfg.warmup_steps, sched_epochs * steps_per_epoch
        )
        ema = EMA(policy, cfg.ema_power, cfg.ema_max)
        start, step, wall_before = 0, 0, 0.0
        ckpt = self.run.load_checkpoint()
        if ckpt is not None:
            policy.load_state_dict(ckpt["policy"])
            ema.load_state_dict(ckpt["ema"])
            opt.load_state_dict(ckpt["optimizer"])
            sched.load_state_dict(ckpt["scheduler"])
            set_rng_states(ckpt)
            start, step, wall_before = ckpt["epoch"] + 1, ckpt["step"], ckpt["wall_s"]
            log.info("resuming %s from epoch %d", spec.run_id, start)
        else:  # records of an attempt whose weights are gone (another machine): start afresh
            for path in (self.run.evals, self.run.train_log):
                path.unlink(missing_ok=True)
        # epochs trained after the checkpoint are trained again: their log lines go
        kept = [r for r in read_jsonl(self.run.train_log) if r.get("epoch", -1) < start]
        if self.run.train_log.exists():
            write_jsonl(self.run.train_log, kept)
        evals = eval_epochs(cfg)
        recorded = {r["epoch"] for r in self.run.read_evals()}
        logger = make_logger(cfg.logger, self.run.weights, spec.run_id, to_dict(spec))
        t0 = time.perf_counter() - wall_before
        envs: list[Any] = []
        bar = tqdm(
            range(start, cfg.epochs + 1),
            desc=f"{spec.method} {spec.task} s{spec.seed}",
            unit="ep",
            disable=not self.progress,
        )
        try:
            with stop_signals() as stop:
                for epoch in bar:
                    train_loss, step = self._train_epoch(
                        policy, opt, sched, ema, logger, epoch, step
                    )
                    append_jsonl(
                        self.run.train_log, {"epoch": epoch, "step": step, "loss": train_loss}
                    )
                    bar.set_postfix(loss=f"{train_loss:.4f}", step=step)
                    evaluated = False
                    if epoch in evals and epoch not in recorded:
                        with isolated_rng():  # evaluating never moves training's RNGs
                            envs = envs or self._make_envs(self._seeds()[0])
                            rec = self._evaluate(ema.model, envs, tag=f"epoch{epoch}")
                        rec.update(
                            epoch=epoch,
                            step=step,
                            train_loss=train_loss,
                            lr=sched.get_last_lr()[0],
                            wall_s=time.perf_counter() - t0,
                        )
                        append_jsonl(self.run.evals, rec)
                        logger.log_eval(step, rec)
                        recorded.add(epoch)
                        evaluated = True
                        bar.set_postfix(loss=f"{train_loss:.4f}", success=rec["success_rate"])
                    last = epoch == cfg.epochs
                    if evaluated or last or stop or epoch % max(1, cfg.ckpt_every) == 0:
                        self.run.save_checkpoint(
                            {
                                "policy": policy.state_dict(),
                                "ema": ema.state_dict(),
                                "optimizer": opt.state_dict(),
                                "scheduler": sched.state_dict(),
                                **rng_states(),
                                "epoch": epoch,
                                "step": step,
                                "wall_s": time.perf_counter() - t0,
                            }
                        )
                    if stop and not last:
                        break
            if stop and epoch != cfg.epochs:
                raise Preempted(f"signal {stop['signal']} at epoch {epoch}; checkpointed")
        finally:
            bar.close()
            logger.close()
            for env in envs:
                env.close()
        return self._finish(ema.model, step, time.perf_counter() - t0)

    def _make_envs(self, seed: int) -> list[Any]:
        """Return the eval_batch evaluation envs (at most one per episode) that run episodes in
        lockstep; the first seeded with `seed`, the others with the seeds after it."""
        n = max(1, min(self.cfg.eval_batch, self.cfg.eval_episodes))
        envs: list[Any] = []
        try:
            for i in range(n):
                envs.append(self._make_env(seed + 2 * i))
        except BaseException:
            for env in envs:
                env.close()
            raise
        return envs

    def _make_env(self, seed: int) -> Any:
        """Return one evaluation env, `episode_length` applied when the profile sets one."""
        env = self.suite.make_env(self.spec.task, seed, self.cfg.num_points)
        if self.cfg.episode_length:
            if not hasattr(env, "set_episode_length"):
                env.close()
                raise UserError(
                    f"train.episode_length={self.cfg.episode_length}: the {self.suite.name} "
                    "suite's env has no set_episode_length"
                )
            env.set_episode_length(self.cfg.episode_length)
        return env

    def _train_epoch(
        self, policy: Any, opt: Any, sched: Any, ema: EMA, logger: Any, epoch: int, step: int
    ) -> tuple[float, int]:
        """Train one epoch; return (mean loss, step count after it). The losses stay on the
        device until the epoch ends (one host synchronisation per epoch, not per step); a
        non-finite loss raises NonFiniteLoss before anything of the epoch is checkpointed."""
        policy.train()
        log_steps = not isinstance(logger, NullLogger)
        policy.diagnostics = log_steps
        losses, first = [], step
        for batch in self._loader(epoch):
            batch = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
            loss, logs = policy.compute_loss(batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            ema.update(policy)
            step += 1
            losses.append(loss.detach())
            if log_steps:
                logger.log_train(step, {**_floats(logs), "lr": sched.get_last_lr()[0]})
        values = torch.stack(losses).cpu().double().numpy()
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise NonFiniteLoss(
                f"loss is {values[bad[0]]} at epoch {epoch}, step {first + int(bad[0])}; "
                "lower the learning rate or check the data"
            )
        return float(np.mean(values)), step

    def _seeds(self, episodes: range | None = None) -> list[int]:
        from mp1bench.data.demos import eval_seed

        episodes = range(self.cfg.eval_episodes) if episodes is None else episodes
        return [eval_seed(self.spec.seed, e) for e in episodes]

    def _evaluate(
        self, model: Any, envs: list[Any], seeds: list[int] | None = None, tag: str = "final"
    ) -> dict[str, Any]:
        from mp1bench.evaluate import rollout

        model.eval()
        path = self.cfg.inference_path
        if path != "plain":
            if path == "graph" and self.device.type != "cuda":
                raise UserError("train.inference_path=graph needs a CUDA device")
            model.enable_fast_inference(
                1, self.device, cuda_graph=path == "graph", compile=path == "compile"
            )
        start = time.perf_counter()
        try:
            result = rollout(
                envs,
                model.act,
                seeds or self._seeds(),
                self.cfg.n_obs_steps,
                self.info.success_rule,
                self.device,
                progress=self.progress,
                tail=self.cfg.n_obs_steps if self.cfg.success_rule == "released" else None,
                video=self.cfg.eval_video,
            )
        finally:
            if path != "plain":
                model.disable_fast_inference()
        record = {**result.record(), "eval_s": time.perf_counter() - start, "nfe": model.nfe}
        if result.videos:
            record["videos"] = self._save_videos(result, tag)
        return {**record, "inference_path": path}

    def _save_videos(self, result: Any, tag: str) -> list[str]:
        """Write the evaluation's recorded episodes to videos/<tag>_s<seed>.gif in the run's
        records folder; return their paths relative to it."""
        lo, hi = np.asarray(self.info.crop_min), np.asarray(self.info.crop_max)
        out = []
        for video, step in zip(result.videos, result.success_step):
            name = f"videos/{tag}_s{video.seed}.gif"
            video.save(self.run.path / name, step, lo, hi)
            out.append(name)
        return out

    def _finish(self, model: torch.nn.Module, step: int, wall: float) -> dict[str, Any]:
        from mp1bench.profiles import load_profile

        started = time.perf_counter()
        variants = self._evaluate_variants(model)
        variants_s = time.perf_counter() - started
        records = self.run.read_evals()
        rates = [r["success_rate"] for r in records]
        top = sorted(rates, reverse=True)[:5]
        profile = load_profile(self.spec.profile)
        summary = {
            "run_id": self.spec.run_id,
            "method": self.spec.method,
            "task": self.spec.task,
            "seed": self.spec.seed,
            "profile": profile.name,
            "profile_deviations": list(profile.deviations),
            "epochs": self.cfg.epochs,
            "steps": step,
            "eval_episodes": self.cfg.eval_episodes,
            "eval_epochs": [r["epoch"] for r in records],
            "success_rates": rates,
            "top5_mean": float(np.mean(top)) if top else float("nan"),
            "final": rates[-1] if rates else float("nan"),
            "best": max(rates) if rates else float("nan"),
            "infer_ms_median": float(np.median([r["infer_ms_median"] for r in records])),
            "nfe": model.nfe,
            "variants": variants,
            "variants_s": variants_s,  # not in wall_s: the inference-only variants' evaluations
            "demo_digest": self.demo_digest,
            "n_params": sum(p.numel() for p in model.parameters()),
            "wall_s": wall,
            "device": str(self.device),
            "where": _where(),
            "finished_at": datetime.now(UTC).isoformat(),
            "policy_config": to_dict(self.pcfg),
            "train_config": to_dict(self.cfg),
        }
        torch.save({"ema": model.state_dict(), "spec": to_dict(self.spec)}, self.run.final)
        write_json(self.run.summary, summary)
        self.run.ckpt.unlink(missing_ok=True)
        return summary


def train(spec: RunSpec, **kwargs: Any) -> dict[str, Any]:
    """Train `spec` (see Trainer) and return its summary."""
    return Trainer(spec, **kwargs)()


__all__ = ["NonFiniteLoss", "Preempted", "Trainer", "eval_epochs", "train"]
