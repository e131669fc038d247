"""The Trainer: one run spec trained end to end through its records (demos, policy, loop,
evaluations, checkpoints, resume, final weights and summary). Running it as a job (the lock,
the failure record, what an exit means) is `runner.run.run_one`'s."""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from mp1bench import registry
from mp1bench.config import FINAL_FIRST_EPISODE, RunSpec, to_dict
from mp1bench.data.demos import DemosStopped, generate_demos
from mp1bench.data.sampler import build_dataset
from mp1bench.data.store import check_store, read_store
from mp1bench.errors import UserError
from mp1bench.evaluate.evaluator import RunEvaluator, close_envs, evaluate_variants
from mp1bench.evaluate.workers import WorkerLost
from mp1bench.host import stop_signals, where
from mp1bench.interface import Shapes
from mp1bench.loggers import make_logger
from mp1bench.nn.ema import EMA
from mp1bench.profiles import configs_of, load_profile, split_overrides
from mp1bench.records import Evaluation, RunRecords, weights
from mp1bench.rng import isolated_rng
from mp1bench.train.resume import resume
from mp1bench.train.steps import (
    Loop,
    choose_device,
    make_optimizer,
    make_schedule,
    train_epoch,
    training_device,
)
from mp1bench.train.summary import run_summary

log = logging.getLogger(__name__)
SIGNAL_GRACE_S = 1.0
"""How long a run whose evaluation worker is gone waits for the signal that may have stopped
both (one sent to every process of a job) before it calls the worker crashed."""


class Preempted(RuntimeError):
    """A signal (SIGTERM, SIGUSR2) asked the run to stop; a checkpoint was written."""


class Trainer:
    """Trains one run spec end to end in its run folder (re-entrant: resumes from it)."""

    def __init__(
        self,
        spec: RunSpec,
        results: str | Path | None = None,
        data: str | Path | None = None,
        runtime: list[str] | None = None,
        progress: bool = True,
        variants: Mapping[str, tuple[str, ...]] | None = None,
    ) -> None:
        self.spec = spec
        self.records = RunRecords.of(spec.run_id, results)
        self.data = data
        # bars on a terminal; in a log (not a terminal) one plain line per evaluation instead
        self.progress = progress and sys.stderr.isatty()
        self.lines = progress and not sys.stderr.isatty()
        self.variants = dict(variants or {})
        # `runtime` reaches training and the run's own evaluations only through its train
        # settings (device, threads, inference path, logger, videos); its policy settings (NFE,
        # DDIM steps) only a re-evaluation (`pretrained.reevaluate`): records never mix them
        train_rt, _ = split_overrides(list(runtime or []), registry.get_policy_class(spec.method))
        self.pcfg, self.cfg = configs_of(spec, [f"train.{item}" for item in train_rt])
        self.device = choose_device(self.cfg.device)

    def __call__(self) -> dict[str, Any]:
        """Run (or resume, or return the finished summary of) the spec; returns its summary."""
        if self.records.done and (done := self.records.summary_or_set_aside()) is not None:
            return done.record()  # a corrupt one is set aside: trained again
        fresh = not self.records.exists()
        self.records.write_spec(self.spec, scratch=_is_scratch(self.spec.profile))
        self.records.clean_temporaries()
        self.records.clear_error()
        self.records.note_host({**where(), "time": datetime.now(UTC).isoformat()})
        try:
            return self._train()
        except UserError:
            if fresh and not self.records.has_checkpoint() and not self.records.started():
                self.records.remove()  # refused on bad input before any epoch: leave nothing
            raise

    def _setup(self, stop: Mapping[str, Any] | None = None) -> Any:
        """Return the policy at its seeded initial weights, its normaliser fit; set
        `evaluator`, `dataset` and `demo_digest` (generating the demos if needed; a set
        `stop` flag stops that between episodes with DemosStopped)."""
        cfg, spec = self.cfg, self.spec
        if cfg.num_threads > 0:
            torch.set_num_threads(cfg.num_threads)
        self.evaluator = RunEvaluator(spec, cfg, self.device, self.records.path, self.progress)
        info = self.evaluator.info
        store_path = generate_demos(
            spec.task, cfg.n_demos, cfg.num_points, cfg.demo_seed, self.data, self.progress, stop
        )
        store = read_store(store_path)
        check_store(store, cfg.num_points, info.agent_pos_dim, info.action_dim)
        self.demo_digest = store.digest()
        self.dataset, normalizer = build_dataset(store, cfg)
        self.dataset.to_device(self.device)  # kept on the GPU when it fits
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
        policy = registry.get_policy_class(spec.method)(self.pcfg, shapes)
        policy.set_normalizer(normalizer)
        return policy.to(self.device)

    def _loader(self, epoch: int) -> Iterator[dict[str, torch.Tensor]]:
        """Return the epoch's shuffled batches (the order DataLoader(shuffle=True) gives)."""
        gen = torch.Generator().manual_seed(self.spec.seed * 100_003 + epoch)
        return self.dataset.epoch(self.cfg.batch_size, gen)

    def _train(self) -> dict[str, Any]:
        """Train every epoch not yet trained: epoch, evaluate if due, checkpoint, stop."""
        training_device(self.spec, self.cfg.device)  # a full-scale profile refuses a CPU
        cfg, spec = self.cfg, self.spec
        with stop_signals() as stop:  # a signal while demos are generated stops them at once
            try:
                loop = self._start_loop(stop)
            except DemosStopped:
                loop = None
        if stop:  # before the first epoch: nothing trained, nothing to checkpoint
            if loop is not None:
                loop.logger.close()
            raise Preempted(f"signal {stop['signal']} before the first epoch; nothing to save")
        assert loop is not None
        bar = tqdm(
            range(loop.start, cfg.epochs + 1),
            desc=f"{spec.method} {spec.task} s{spec.seed}",
            unit="ep",
            disable=not self.progress,
        )
        saved = time.perf_counter()  # when the last checkpoint was written (for ckpt_every_min)
        lost: WorkerLost | None = None
        kept = loop.start - 1 if loop.start > 0 else None  # the epoch of the last checkpoint
        try:
            with stop_signals() as stop:
                for epoch in bar:
                    loss = self._epoch(loop, epoch, bar)
                    try:
                        evaluated = self._evaluate_if_due(loop, epoch, loss, bar)
                    except WorkerLost as exc:
                        if not stop:  # a signal to every process may reach the worker first
                            time.sleep(SIGNAL_GRACE_S)
                        if not stop:
                            raise  # a crashed or killed worker: the run fails
                        lost = exc  # the signal stopped the workers too: no checkpoint here
                        break
                    last = epoch == cfg.epochs
                    late = 0 < cfg.ckpt_every_min * 60 <= time.perf_counter() - saved
                    if evaluated or last or stop or late or epoch % max(1, cfg.ckpt_every) == 0:
                        self.records.save_checkpoint(loop.checkpoint(epoch))
                        saved, kept = time.perf_counter(), epoch
                    if stop and not last:
                        break  # leave stop_signals first: it hands the signal on
            if lost is not None:
                since = f"epoch {kept}" if kept is not None else "the start (none was written)"
                raise Preempted(
                    f"signal {stop['signal']} at epoch {epoch} stopped its evaluation workers "
                    f"({lost}); the run resumes from its last checkpoint, {since}"
                )
            if stop and epoch != cfg.epochs:
                raise Preempted(f"signal {stop['signal']} at epoch {epoch}; checkpointed")
        finally:
            bar.close()
            loop.logger.close()
            close_envs(loop.envs)
        return self._finish(loop.ema.model, loop.step, loop.wall(), loop.train_cpu_s)

    def _start_loop(self, stop: Mapping[str, Any] | None = None) -> Loop:
        """Return the loop at its start: fresh, or resumed from the run's checkpoint (its
        weights, optimiser, schedule, EMA and random states; the logs cut back to it)."""
        cfg, spec = self.cfg, self.spec
        policy = self._setup(stop)
        opt = make_optimizer(policy, cfg)
        sched = make_schedule(opt, cfg, math.ceil(len(self.dataset) / cfg.batch_size))
        ema = EMA(policy, cfg.ema_power, cfg.ema_max)
        logger = make_logger(cfg.logger, self.records.weights_dir, spec.run_id, to_dict(spec))
        loop = Loop(policy, opt, sched, ema, logger, precision=cfg.precision)
        resume(loop, self.records, cfg)
        return loop

    def _epoch(self, loop: Loop, epoch: int, bar: Any) -> float:
        """Train one epoch, log its mean loss and return it."""
        cpu = time.process_time()
        loss = train_epoch(loop, self._loader(epoch), self.device, epoch)
        loop.add_train_cpu(cpu)
        self.records.log_epoch(epoch, loop.step, loss)
        bar.set_postfix(loss=f"{loss:.4f}", step=loop.step)
        return loss

    def _evaluate_if_due(self, loop: Loop, epoch: int, loss: float, bar: Any) -> bool:
        """Evaluate the EMA weights if `epoch` is due and not yet recorded; return whether."""
        if epoch not in loop.due:
            return False
        with isolated_rng():  # evaluating never moves training's RNGs
            loop.envs = loop.envs or self.evaluator.make_envs()
            rec = self.evaluator.evaluate(loop.ema.model, loop.envs, tag=f"epoch{epoch}")
        ev = Evaluation.of(
            rec,
            epoch=epoch,
            step=loop.step,
            train_loss=loss,
            lr=loop.sched.get_last_lr()[0],
            wall_s=loop.wall(),
            train_cpu_s=loop.train_cpu_s,
        )
        self.records.append_evaluation(ev)
        loop.logger.log_eval(loop.step, ev.record())
        loop.due.discard(epoch)
        bar.set_postfix(loss=f"{loss:.4f}", success=rec["success_rate"])
        if self.lines:
            print(
                f"{self.spec.method} {self.spec.task} s{self.spec.seed}: epoch {epoch}/"
                f"{self.cfg.epochs}, step {loop.step:,}, loss {loss:.4f}, success "
                f"{ev.success_rate:.2f} ({ev.k}/{ev.n}), {loop.wall():.0f} s",
                file=sys.stderr,
                flush=True,
            )
        return True

    def _evaluate_held_out(self, model: torch.nn.Module) -> list[str]:
        """Evaluate the final EMA weights on train.final_episodes held-out episodes (from
        FINAL_FIRST_EPISODE), recorded as the variant "final<N>" once; return its name, or
        none when the setting is 0."""
        n = self.cfg.final_episodes
        if not n:
            return []
        name = f"final{n}"
        if self.records.variant(name) is None:
            episodes = range(FINAL_FIRST_EPISODE, FINAL_FIRST_EPISODE + n)
            with isolated_rng():
                rec = self.evaluator.evaluate(model, seeds=self.evaluator.seeds(episodes))
            self.records.append_variant(name, Evaluation.of(rec, name=name, epoch=self.cfg.epochs))
        return [name]

    def _finish(
        self, model: torch.nn.Module, step: int, wall: float, train_cpu: float | None = None
    ) -> dict[str, Any]:
        """Evaluate the inference-only variants, write final.pt and summary.json, drop the
        checkpoint; return the summary."""
        started = time.perf_counter()
        variants = evaluate_variants(self.records, model, self.pcfg, self.evaluator, self.variants)
        variants += self._evaluate_held_out(model)
        summary = dataclasses.replace(
            run_summary(self, model, step, wall, train_cpu),
            variants=tuple(variants),
            variants_s=time.perf_counter() - started,  # not in wall_s: the variants' evals
        )
        self.records.save_weights(weights.pack(self.spec, model, self.pcfg))
        self.records.write_summary(summary)
        self.records.drop_checkpoint()
        return summary.record()


def _is_scratch(profile: str) -> bool:
    """Return whether `profile` is a throwaway one (its runs' records never committed)."""
    try:
        return load_profile(profile).scratch
    except UserError:  # a profile file that is gone: its runs are kept
        return False


def train(spec: RunSpec, **kwargs: Any) -> dict[str, Any]:
    """Train `spec` (see Trainer) and return its summary."""
    return Trainer(spec, **kwargs)()


__all__ = ["Preempted", "Trainer", "train"]
