"""The scaling report's numbers: every recorded evaluation of each training run (finished or
not), and the curves over seeds drawn from them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd
import scipy.stats as sps

from mp1bench.config import TrainConfig, apply_overrides, eval_epochs
from mp1bench.errors import UserError
from mp1bench.grid import Job, expand
from mp1bench.records import RunRecords
from mp1bench.report.stats import wilson_interval

EVAL_COLUMNS = [
    "group", "method", "task", "seed", "run_id", "profile", "epochs", "state", "expected",
    "evaluated",
    "epoch", "step", "train_s", "train_cpu_s", "success_rate", "k", "n",
]  # fmt: skip
NUMERIC = ["epoch", "step", "train_s", "train_cpu_s", "success_rate", "k", "n"]


def eval_points(
    experiment: str,
    results_root: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> pd.DataFrame:
    """Return one row per recorded evaluation of each training run of `experiment` (columns
    EVAL_COLUMNS), whatever the run's state (done, running, partial); `train_s` is the run's
    wall time at that evaluation less its evaluations' time, `train_cpu_s` the CPU seconds its
    training epochs took (NaN where the record predates it), `expected` the evaluations its
    train config implies. A run with no evaluation yet has one row with step NaN, so that it
    is counted."""
    rows = []
    for job in expand(experiment, seeds=seeds, profile=profile).jobs:
        if not job.runtime:
            rows += _run_points(job, results_root)
    return pd.DataFrame(rows, columns=EVAL_COLUMNS).astype(dict.fromkeys(NUMERIC, float))


def _run_points(job: Job, results_root: str | Path | None) -> list[dict[str, Any]]:
    """Return the rows of one training run: one per recorded evaluation (one with step NaN
    when it has none)."""
    spec = job.spec
    cfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
    records = RunRecords.of(spec.run_id, results_root)
    try:
        state, evals = records.state(spec)["state"], records.evaluations()
    except UserError:
        state, evals = "failed", []
    if state in ("running", "partial"):  # a report is of the records, not of who runs
        state = "part-way"
    base = {
        "group": job.group, "method": spec.method, "task": spec.task, "seed": spec.seed,
        "run_id": spec.run_id, "profile": spec.profile, "epochs": cfg.epochs, "state": state,
        "expected": len(eval_epochs(cfg)), "evaluated": len(evals),
    }  # fmt: skip
    rows, eval_s = [], 0.0
    for ev in evals:
        eval_s += ev.eval_s
        wall = ev.wall_s if ev.wall_s is not None else math.nan
        rows.append(
            {
                **base,
                "epoch": ev.epoch,
                "step": ev.step,
                "train_s": wall - eval_s,
                "train_cpu_s": math.nan if ev.train_cpu_s is None else ev.train_cpu_s,
                "success_rate": ev.success_rate,
                "k": ev.k,
                "n": ev.n,
            }
        )
    return rows or [{**base, "epoch": math.nan, "step": math.nan}]


def curves(points: pd.DataFrame, x: str = "step") -> pd.DataFrame:
    """Return per (group, method, task, x) the mean success (%) over the seeds evaluated there
    and its 95% band: Wilson's interval of the pooled episodes for one seed, the t interval
    over seeds for more; `partial` marks points where some seed's run is not finished. Groups,
    methods and tasks keep the order they first come in (the experiment file's), x ascends."""
    rows = []
    pts = points[points.step.notna()]
    keys = ["group", "method", "task"]
    first = {k: {v: i for i, v in enumerate(dict.fromkeys(points[k]))} for k in keys}
    pts = pts.sort_values(keys + [x], key=lambda c: c.map(first[c.name]) if c.name in first else c)
    for (group, method, task, xv), g in pts.groupby(keys + [x], sort=False):
        rates = 100.0 * g.success_rate.to_numpy()
        if len(g) == 1:
            lo, hi = wilson_interval(int(g.k.iloc[0]), int(g.n.iloc[0]))
            lo, hi = 100.0 * lo, 100.0 * hi
        else:
            half = sps.t.ppf(0.975, len(g) - 1) * rates.std(ddof=1) / math.sqrt(len(g))
            lo, hi = max(0.0, rates.mean() - half), min(100.0, rates.mean() + half)
        rows.append(
            {
                "group": group,
                "method": method,
                "task": task,
                x: xv,
                "mean": rates.mean(),
                "lo": lo,
                "hi": hi,
                "seeds": len(g),
                "partial": bool((g.state != "done").any()),
            }
        )
    cols = ["group", "method", "task", x, "mean", "lo", "hi", "seeds", "partial"]
    return pd.DataFrame(rows, columns=cols)


def training_clock(points: pd.DataFrame) -> tuple[str, str, str]:
    """Return the column the time figure draws, its axis label and the report's line on it:
    CPU seconds in training epochs when every evaluation has them (pauses and other
    processes' load leave them as they are), else wall time less evaluations."""
    pts = points[points.step.notna()]
    if len(pts) and pts.train_cpu_s.notna().all():
        return (
            "train_cpu_s",
            "training CPU time (hours, all the run's threads; log)",
            "training time is the CPU time of the runs' training epochs (evaluations, pauses "
            "and other processes' load left out)",
        )
    return (
        "train_s",
        "training time (wall hours less evaluations; log)",
        "training time is the runs' wall time less their evaluations: some records predate "
        "CPU-time accounting, so a pause or a loaded machine stretches their curves to the right",
    )


def curve_by_seed_mean(points: pd.DataFrame, clock: str = "train_s") -> pd.DataFrame:
    """Return per (group, method, task, step) the mean success (%) over seeds, its seed count,
    the mean training seconds (column `clock`) and whether it is part-way."""
    keys = ["group", "method", "task", "step"]
    out = curves(points, "step")
    secs = points[points.step.notna()].groupby(keys)[clock].mean().rename("train_s")
    if out.empty:
        return out.assign(train_s=pd.Series(dtype=float))
    return out.merge(secs.reset_index(), on=keys, how="left")
