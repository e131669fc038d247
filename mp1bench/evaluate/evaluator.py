"""The evaluation of a run's policy: its episode seeds, its envs, the inference path it is
evaluated on, its rollout videos, and its inference-only variants (NFE, DDIM steps)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mp1bench import registry
from mp1bench.config import RunSpec, TrainConfig, settings_of, to_dict
from mp1bench.data.demos import eval_seed
from mp1bench.errors import UserError
from mp1bench.evaluate.rollout import rollout
from mp1bench.evaluate.workers import EnvRecipe, make_remote_envs
from mp1bench.nn.precision import precision_flags
from mp1bench.profiles import configs_of
from mp1bench.records.run import RunRecords
from mp1bench.records.schema import Evaluation


@dataclasses.dataclass
class RunEvaluator:
    """Evaluates policies of one run spec under one TrainConfig (episodes, eval batch, success
    rule, inference path, videos) on `device`; videos go under the run's records folder."""

    spec: RunSpec
    cfg: TrainConfig
    device: torch.device
    records: Path
    progress: bool = True

    def __post_init__(self) -> None:
        self.suite, self.info = registry.find_task(self.spec.task)

    def under(self, cfg: TrainConfig) -> RunEvaluator:
        """Return the evaluator of the same run under another TrainConfig (a variant's)."""
        return dataclasses.replace(self, cfg=cfg)

    def seeds(self, episodes: range | None = None) -> list[int]:
        """Return the env seeds of evaluation episodes `episodes` (default: the run's own)."""
        episodes = range(self.cfg.eval_episodes) if episodes is None else episodes
        return [eval_seed(self.spec.seed, e) for e in episodes]

    def make_env(self, seed: int) -> Any:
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

    def make_envs(self, seed: int | None = None) -> list[Any]:
        """Return the eval_batch envs (at most one per episode) that run episodes in lockstep;
        the first seeded with `seed` (default: the first episode's), the others after it."""
        seed = self.seeds()[0] if seed is None else seed
        n = max(1, min(self.cfg.eval_batch, self.cfg.eval_episodes))
        if self.cfg.eval_workers > 1 and n > 1:  # stepped in worker processes
            length = self.cfg.episode_length
            recipes = [
                EnvRecipe(self.spec.task, seed + 2 * i, self.cfg.num_points, length)
                for i in range(n)
            ]
            return make_remote_envs(recipes, self.cfg.eval_workers)
        envs: list[Any] = []
        try:
            for i in range(n):
                envs.append(self.make_env(seed + 2 * i))
        except BaseException:
            close_envs(envs)
            raise
        return envs

    def evaluate(
        self,
        model: Any,
        envs: list[Any] | None = None,
        seeds: list[int] | None = None,
        tag: str = "final",
    ) -> dict[str, Any]:
        """Return the evaluation record (evals.jsonl's fields) of `model` on `seeds` (default:
        the run's episodes) in `envs` (default: made here, and closed after)."""
        seeds = seeds or self.seeds()
        if envs is None:
            owned = self.make_envs(seeds[0])
            try:
                return self.evaluate(model, owned, seeds, tag)
            finally:
                close_envs(owned)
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
            with precision_flags(self.cfg.precision):  # TF32 as the run trained, never by default
                result = rollout(
                    envs,
                    model.act,
                    seeds,
                    self.cfg.n_obs_steps,
                    self.info.success_rule,
                    self.device,
                    progress=self.progress,
                    tail=self.cfg.n_obs_steps if self.cfg.success_rule == "released" else None,
                    video=self.cfg.eval_video,
                    action_dim=self.info.action_dim,
                )
        finally:
            if path != "plain":
                model.disable_fast_inference()
        record = {**result.record(), "eval_s": time.perf_counter() - start, "nfe": model.nfe}
        if result.videos:
            record["videos"] = self._save_videos(result, tag)
        return {**record, "inference_path": path}

    def _save_videos(self, result: Any, tag: str) -> list[str]:
        """Write the recorded episodes to videos/<tag>_s<seed>.gif under the records folder;
        return their paths relative to it."""
        lo, hi = np.asarray(self.info.crop_min), np.asarray(self.info.crop_max)
        out = []
        for video, step in zip(result.videos, result.success_step):
            name = f"videos/{tag}_s{video.seed}.gif"
            video.save(self.records / name, step, lo, hi)
            out.append(name)
        return out


def close_envs(envs: list[Any]) -> None:
    """Close every env of `envs`."""
    for env in envs:
        env.close()


NOT_IN_NUMBERS = settings_of(TrainConfig, "inference_only", "pace_only")
"""TrainConfig fields that change where, how fast or with what side output a run goes, never
its recorded numbers (`config.settings_of`): variant reuse ignores them (a Slurm run carries
num_threads and device that a variant's settings, rebuilt from the spec, lack)."""


def numbers_settings(pcfg: Any, cfg: TrainConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Return (policy settings, train settings) that change an evaluation's numbers: all of
    the policy's (NFE, DDIM steps, ...), the train config less NOT_IN_NUMBERS."""
    train = {k: v for k, v in to_dict(cfg).items() if k not in NOT_IN_NUMBERS}
    return to_dict(pcfg), train


def evaluate_variants(
    records: RunRecords, model: Any, pcfg: Any, evaluator: RunEvaluator, variants: dict[str, tuple]
) -> list[str]:
    """Evaluate the weights of `model` (built with `pcfg`) under every inference-only variant
    {name: runtime overrides} of `evaluator`'s spec, recording each one not yet recorded
    (evals/<variant>.jsonl, through the run's records); return the variant names. A variant
    whose settings are the run's own takes the final evaluation's record (the same weights,
    settings and per-episode seeds give the same record)."""
    spec, epochs = evaluator.spec, evaluator.cfg.epochs
    final = [ev for ev in records.evaluations() if ev.epoch == epochs]
    own = numbers_settings(pcfg, evaluator.cfg)
    for name, runtime in variants.items():
        if records.variant(name) is not None:
            continue
        v_pcfg, v_cfg = configs_of(spec, list(runtime))
        # the run's own place and pace (device, threads, inference path, logger, videos)
        keep = {k: getattr(evaluator.cfg, k) for k in NOT_IN_NUMBERS}
        v_cfg = dataclasses.replace(v_cfg, **keep)
        if final and numbers_settings(v_pcfg, v_cfg) == own:
            rec = {**final[0].record(), "reused": "final evaluation"}
        else:
            rec = evaluate_as(model, v_pcfg, evaluator.under(v_cfg))
        records.append_variant(name, Evaluation.of(rec, name=name, epoch=epochs))
    return list(variants)


def evaluate_as(model: Any, pcfg: Any, evaluator: RunEvaluator) -> dict[str, Any]:
    """Return `evaluator`'s record of `model`'s weights in a policy built with `pcfg` (the
    inference-only settings of a variant)."""
    policy = type(model)(pcfg, model.shapes)
    policy.load_state_dict(model.state_dict())
    return evaluator.evaluate(policy.to(evaluator.device))
