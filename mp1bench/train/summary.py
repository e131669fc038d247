"""summary.json of a finished run: what ran, its evaluations and scores, its cost, where."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import numpy as np
import torch

from mp1bench.config import to_dict
from mp1bench.host import where
from mp1bench.profiles import load_profile
from mp1bench.records import SCHEMA, Summary, protocols
from mp1bench.train.steps import STEP_CODE


def run_summary(
    trainer: Any, model: torch.nn.Module, step: int, wall: float, train_cpu: float | None = None
) -> Summary:
    """Return the summary (less the variants) of `trainer`'s finished run: what ran, its
    evaluations and scores, its cost and where it ran. Raises RuntimeError if an evaluation
    its config implies is not recorded (a run is never summarised as whole without it)."""
    records = trainer.records.evaluations()
    lost = trainer.records.missing(trainer.cfg)
    if lost:
        raise RuntimeError(f"evaluations of epochs {lost} are not recorded; rerun the run")
    rates = [r.success_rate for r in records]
    profile = load_profile(trainer.spec.profile)
    nan = float("nan")
    return Summary.read(
        {
            "schema": SCHEMA,
            "run_id": trainer.spec.run_id,
            "method": trainer.spec.method,
            "task": trainer.spec.task,
            "seed": trainer.spec.seed,
            "profile": profile.name,
            "profile_deviations": list(profile.deviations),
            "epochs": trainer.cfg.epochs,
            "steps": step,
            "eval_episodes": trainer.cfg.eval_episodes,
            "eval_epochs": [r.epoch for r in records],
            "success_rates": rates,
            "top5_mean": protocols.paper_top5(rates) if rates else nan,
            "final": protocols.final(rates) if rates else nan,
            "best": protocols.best(rates) if rates else nan,
            "infer_ms_median": float(np.median([r.infer_ms_median for r in records])),
            "nfe": model.nfe,
            "demo_digest": trainer.demo_digest,
            "n_params": sum(p.numel() for p in model.parameters()),
            "wall_s": wall,
            "train_cpu_s": train_cpu,
            "device": str(trainer.device),
            "precision": trainer.cfg.precision,
            "step_code": STEP_CODE,
            "where": where(),
            "finished_at": datetime.now(UTC).isoformat(),
            "policy_config": to_dict(trainer.pcfg),
            "train_config": to_dict(trainer.cfg),
        },
        "a new summary",
    )
