"""The calibration of the cost model on the runs this machine has already finished: per
method and profile, seconds per training step and per evaluation env step, and evaluation env
steps per episode per task. Seconds per training step come from the runs of the current
training step (`step_code`, train.steps.STEP_CODE) where a method has any at the profile;
else from older runs scaled by the measured ratio of the two steps (STEP_RATIO, step_ratio)."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mp1bench.errors import UserError
from mp1bench.records import RunRecords, finished_runs
from mp1bench.train.steps import STEP_CODE

STEP_RATIO = {
    2: {"mp1": 0.53, "dp3": 0.74, "simple_dp3": 0.87, "flowpolicy": 0.68},
    3: {"mp1": 0.49, "dp3": 0.72, "simple_dp3": 0.79, "flowpolicy": 0.68},
}
"""Seconds per step of each training step code over those of step code 1, per method: the
median paired ratios of `make bench-train` (results/train_step_cpu.md, one thread, the cpu
profile's size; code 3 on real demo windows, code 2 on random data). A method not listed (a
plugin) is taken at 1."""


def step_ratio(method: str, code: int) -> float:
    """Return the factor that turns seconds per step of a run of step `code` into the current
    step's (train.steps.STEP_CODE)."""

    def vs_first(c: int) -> float:
        return 1.0 if c <= 1 else STEP_RATIO.get(c, {}).get(method, 1.0)

    return vs_first(STEP_CODE) / vs_first(code)


@dataclass
class Calibration:
    """Per (method, profile): seconds per training step, per eval env step, steps per episode."""

    step_s: dict[tuple[str, str], float] = field(default_factory=dict)
    env_step_s: dict[tuple[str, str], float] = field(default_factory=dict)
    episode_steps: dict[tuple[str, str, str], float] = field(default_factory=dict)  # +task
    runs: int = 0
    sizes: dict[tuple[str, str], str] = field(default_factory=dict)  # what a step computes

    def key_for(self, spec: Any) -> tuple[str, str] | None:
        """Return the (method, profile) whose timings estimate `spec`: its own, else those of
        another profile whose runs of the method compute the same step (same net, batch and
        points, e.g. cpu for cpu-long); None when there is neither."""
        key = (spec.method, spec.profile)
        if key in self.step_s:
            return key
        size = step_size(spec.policy, spec.train)
        same = [k for k, v in self.sizes.items() if k[0] == spec.method and v == size]
        return min(same) if same else None


def step_size(policy: Mapping[str, Any], train: Mapping[str, Any]) -> str:
    """Return what decides the cost of a training step: the net's sizes, batch and points."""
    keys = ("down_dims", "blocks_per_level", "mid_blocks", "kernel_size", "time_embed_dim")
    net = {k: policy.get(k) for k in keys}
    data = {k: train.get(k) for k in ("batch_size", "num_points", "precision")}
    data["precision"] = data["precision"] or "fp32"
    return json.dumps([net, data], sort_keys=True)


def _calibrate_run(
    records: RunRecords,
    device: str | None,
    sums: dict[tuple[str, str], list[float]],
    per_task: dict[tuple[str, str, str], list[float]],
    current: dict[tuple[str, str], list[float]],
    sizes: dict[tuple[str, str], str],
) -> None:
    """Add one finished run's training and evaluation time to `sums` and `per_task`, and its
    training time to `current` too when the current training step trained it; raise
    ValueError for a run that cannot calibrate (no env steps recorded, another device)."""
    summ = records.summary()
    evals = records.evaluations()
    if summ is None or not evals or any(not e.steps for e in evals):  # older runs: none
        raise ValueError("no evaluation env steps recorded")
    if not math.isfinite(summ.wall_s):
        raise ValueError("no wall time recorded")
    if device and (summ.device or "cpu").split(":")[0] != device:
        raise ValueError("another device")
    key = (summ.method, summ.profile)
    sizes[key] = step_size(summ.policy_config, summ.train_config)
    eval_s = sum(e.eval_s for e in evals)
    env_steps = sum(sum(e.steps) for e in evals)
    s = sums[key]
    train_s = summ.wall_s - eval_s
    s[0] += train_s * step_ratio(key[0], summ.step_code)
    s[1] += float(summ.steps)
    if summ.step_code >= STEP_CODE:
        current[key][0] += train_s
        current[key][1] += float(summ.steps)
    s[2] += eval_s
    s[3] += env_steps
    t = per_task[(*key, summ.task)]
    t[0] += env_steps
    t[1] += sum(len(e.steps) for e in evals)


def calibrate(results: str | Path | None = None, device: str | None = None) -> Calibration:
    """Return the calibration of every finished run under <results>/records that recorded its
    evaluation env steps (runs of older versions did not, and are skipped); with `device`
    ("cuda", "cpu"), of the runs that trained on that kind of device only."""
    sums: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0, 0.0])
    per_task: dict[tuple[str, str, str], list[float]] = defaultdict(lambda: [0.0, 0.0])
    current: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0])
    cal = Calibration()
    for records in finished_runs(results):
        try:
            _calibrate_run(records, device, sums, per_task, current, cal.sizes)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, UserError):
            continue  # a corrupt or partial record calibrates nothing
        cal.runs += 1
    for key, (train_s, steps, eval_s, env_steps) in sums.items():
        if current[key][1]:  # runs of the current step: they alone say what a step costs
            train_s, steps = current[key]
        cal.step_s[key] = train_s / max(steps, 1)
        cal.env_step_s[key] = eval_s / max(env_steps, 1)
    for key, (env_steps, episodes) in per_task.items():
        cal.episode_steps[key] = env_steps / max(episodes, 1)
    return cal
