"""What a sweep will cost, calibrated on the runs this machine has already finished.

A finished run's records say how long it trained (`wall_s` less the evaluations' `eval_s`)
for how many steps, and how long its evaluations took for how many environment steps. Per
method and profile that gives seconds per training step and per evaluation env step (policy
calls, env steps and renders together); a job's estimate is its training steps times the first
plus its evaluation env steps times the second. Evaluation env steps per episode are those the
same method measured on the same task where it has run (episodes stop at their success), else
the method's mean over its other tasks, else the full episode length.

Seconds per training step come from the runs of the current training step (`step_code`,
train.steps.STEP_CODE) where a method has any at the profile; else from older runs scaled by
the measured ratio of the two steps (STEP_RATIO, step_ratio).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mp1bench.config import TrainConfig, apply_overrides
from mp1bench.errors import UserError
from mp1bench.files import read_json
from mp1bench.profiles import load_profile
from mp1bench.records.layout import RECORDS, results_root
from mp1bench.train import eval_epochs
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
    summary_path: Path,
    device: str | None,
    sums: dict[tuple[str, str], list[float]],
    per_task: dict[tuple[str, str, str], list[float]],
    current: dict[tuple[str, str], list[float]],
    sizes: dict[tuple[str, str], str],
) -> None:
    """Add one finished run's training and evaluation time to `sums` and `per_task`, and its
    training time to `current` too when the current training step trained it; raise
    ValueError for a run that cannot calibrate (no env steps recorded, another device)."""
    summ = read_json(summary_path)
    evals = [json.loads(line) for line in (summary_path.parent / "evals.jsonl").open()]
    if not evals or any(not e.get("steps") for e in evals):  # older runs recorded none
        raise ValueError("no evaluation env steps recorded")
    if device and str(summ.get("device", "cpu")).split(":")[0] != device:
        raise ValueError("another device")
    key = (str(summ["method"]), str(summ["profile"]))
    sizes[key] = step_size(summ.get("policy_config", {}), summ.get("train_config", {}))
    eval_s = sum(float(e["eval_s"]) for e in evals)
    env_steps = sum(sum(e["steps"]) for e in evals)
    s = sums[key]
    train_s = float(summ["wall_s"]) - eval_s
    s[0] += train_s * step_ratio(key[0], int(summ.get("step_code", 1)))
    s[1] += float(summ["steps"])
    if summ.get("step_code", 1) >= STEP_CODE:
        current[key][0] += train_s
        current[key][1] += float(summ["steps"])
    s[2] += eval_s
    s[3] += env_steps
    t = per_task[(*key, str(summ["task"]))]
    t[0] += env_steps
    t[1] += sum(len(e["steps"]) for e in evals)


def calibrate(results: str | Path | None = None, device: str | None = None) -> Calibration:
    """Return the calibration of every finished run under <results>/runs that recorded its
    evaluation env steps (runs of older versions did not, and are skipped); with `device`
    ("cuda", "cpu"), of the runs that trained on that kind of device only."""
    sums: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0, 0.0])
    per_task: dict[tuple[str, str, str], list[float]] = defaultdict(lambda: [0.0, 0.0])
    current: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0])
    cal = Calibration()
    base = results_root(results) / RECORDS
    for summary_path in sorted(base.glob("*/summary.json")) if base.exists() else []:
        try:
            _calibrate_run(summary_path, device, sums, per_task, current, cal.sizes)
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


def _episode_steps(cal: Calibration, method: str, profile: str, task: str, full: int) -> float:
    """Return the env steps an evaluation episode of `task` takes: as measured for the task,
    else the method's mean over its tasks (at `profile`, the calibrating profile), else full."""
    if (method, profile, task) in cal.episode_steps:
        return cal.episode_steps[(method, profile, task)]
    others = [v for (m, p, _t), v in cal.episode_steps.items() if (m, p) == (method, profile)]
    return sum(others) / len(others) if others else float(full)


def estimate(jobs: Iterable[Any], cal: Calibration, windows_per_demo: int = 200) -> dict:
    """Return {"per_method": {method: {"runs", "train_h", "eval_h", "total_h"}}, "total",
    "uncalibrated": [methods]} for training jobs (re-evaluations are not counted)."""
    per: dict[str, dict[str, float]] = {}
    missing: set[str] = set()
    for job in jobs:
        if job.runtime:
            continue
        spec = job.spec
        key = cal.key_for(spec)
        if key is None:
            missing.add(spec.method)
            continue
        cfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
        length = int(cfg.episode_length or spec.task_settings.get("episode_length", 200))
        n_train = math.ceil(cfg.n_demos * (1 - cfg.val_ratio))
        steps = (cfg.epochs + 1) * math.ceil(n_train * windows_per_demo / cfg.batch_size)
        ep_steps = _episode_steps(cal, spec.method, key[1], spec.task, length)
        episodes = len(eval_epochs(cfg)) * cfg.eval_episodes + cfg.final_episodes
        row = per.setdefault(spec.method, {"runs": 0, "train_h": 0.0, "eval_h": 0.0})
        row["runs"] += 1
        row["train_h"] += steps * cal.step_s[key] / 3600
        row["eval_h"] += episodes * ep_steps * cal.env_step_s[key] / 3600
    total = {"runs": 0, "train_h": 0.0, "eval_h": 0.0}
    for row in per.values():
        row["total_h"] = row["train_h"] + row["eval_h"]
        for k in total:
            total[k] += row[k]
    total["total_h"] = total["train_h"] + total["eval_h"]
    return {"per_method": per, "total": total, "uncalibrated": sorted(missing)}


def time_left(job: Any, state: Mapping[str, Any], cal: Calibration) -> float | None:
    """Return the hours an unfinished training run still needs at this machine's calibrated
    pace: the estimate of its epochs after `state["epoch"]` (the last it has logged, of
    `state["epochs"]`) and of its evaluations not yet recorded; None when it has not
    started an epoch or its method has no calibration."""
    if "epoch" not in state or job.runtime:
        return None
    cost = estimate([job], cal)
    row = cost["per_method"].get(job.spec.method)
    if row is None:
        return None
    epochs = int(state["epochs"]) + 1  # epochs 0 .. state["epochs"]
    train = row["train_h"] * max(0, epochs - 1 - int(state["epoch"])) / epochs
    expected = max(1, int(state.get("expected", 1)))
    evals = row["eval_h"] * max(0, expected - int(state.get("evals", 0))) / expected
    return train + evals


def format_estimate(cost: dict, cal: Calibration, unit: str = "single-thread hours") -> str:
    """Return the lines `sweep --dry-run` prints for an estimate() in `unit`."""
    lines = [f"cost ({unit}, calibrated on {cal.runs} finished runs here):"]
    for name, r in [*sorted(cost["per_method"].items()), ("total", cost["total"])]:
        lines.append(
            f"  {name:12s} {int(r['runs']):4d} runs  train {r['train_h']:7.2f} h  "
            f"eval {r['eval_h']:7.2f} h  total {r['total_h']:7.2f} h"
        )
    if cost["uncalibrated"]:
        lines.append(f"  no finished run to calibrate: {', '.join(cost['uncalibrated'])}")
    return "\n".join(lines)


#: Meta-World's episode length in environment steps.
EPISODE_STEPS = 200

#: Meta-World step + 512-point observation on 2 CPU cores (benchmarks/obs_pipeline.py).
ENV_STEP_MS = 7.0


def episode_seconds(
    latency_ms: float, n_action_steps: int, env_step_ms: float, episode_steps: int = EPISODE_STEPS
) -> float:
    """Return the seconds of one evaluation episode: one predict_action per executed action
    chunk plus `episode_steps` environment steps (Meta-World: 200)."""
    calls = math.ceil(episode_steps / n_action_steps)
    return (calls * latency_ms + episode_steps * env_step_ms) / 1e3


def estimate_sweep_cost(
    jobs: Iterable[Any],
    step_ms_by_method: Mapping[str, float],
    episode_s_by_method: Mapping[str, float],
    steps_per_epoch: int | Callable[[Any], int],
    device: str = "",
) -> dict[str, Any]:
    """Return the compute a sweep needs, per method and in total.

    Per job: training = epochs x steps_per_epoch x the method's measured step time (ms), and
    evaluation = the evaluated epochs (`train.eval_epochs`)
    x eval_episodes x the method's measured episode time (s). `steps_per_epoch` is a number, or
    a function of the job (e.g. ceil(n_demos x episode samples / batch_size)). `device` names
    where the step and episode times were measured (the estimate holds for that device only).
    Methods without a measurement are listed under "unmeasured" and left out of the totals.

    Returns {"device", "runs", "per_method": {method: {"runs", "train_steps", "train_h",
    "eval_episodes", "eval_h", "total_h"}}, "total": {the same keys}, "unmeasured": [...]}.
    """
    per: dict[str, dict[str, float]] = {}
    unmeasured: set[str] = set()
    n_runs = 0
    for job in jobs:
        n_runs += 1
        method, train = job.spec.method, dict(job.spec.train)
        if method not in step_ms_by_method or method not in episode_s_by_method:
            unmeasured.add(method)
            continue
        epochs = int(train["epochs"])
        n_evals = len(eval_epochs(apply_overrides(TrainConfig(), train, what="train")))
        spe = steps_per_epoch(job) if callable(steps_per_epoch) else int(steps_per_epoch)
        steps = (epochs + 1) * spe  # epochs 0 .. epochs
        episodes = n_evals * int(train.get("eval_episodes", 0))
        row = per.setdefault(
            method,
            {"runs": 0, "train_steps": 0, "train_h": 0.0, "eval_episodes": 0, "eval_h": 0.0},
        )
        row["runs"] += 1
        row["train_steps"] += steps
        row["train_h"] += steps * step_ms_by_method[method] / 3.6e6
        row["eval_episodes"] += episodes
        row["eval_h"] += episodes * episode_s_by_method[method] / 3600
    total = {"runs": 0, "train_steps": 0, "train_h": 0.0, "eval_episodes": 0, "eval_h": 0.0}
    for row in per.values():
        row["total_h"] = row["train_h"] + row["eval_h"]
        for k in total:
            total[k] += row[k]
    total["total_h"] = total["train_h"] + total["eval_h"]
    return {
        "device": device,
        "runs": n_runs,
        "per_method": per,
        "total": total,
        "unmeasured": sorted(unmeasured),
    }


def format_sweep_cost(cost: Mapping[str, Any]) -> str:
    """Return the lines `mp1bench sweep EXP --dry-run` prints for an estimate_sweep_cost()."""

    def line(name: str, r: Mapping[str, Any]) -> str:
        return (
            f"  {name:12s} {r['runs']:4d} runs {r['train_steps']:>11,d} steps"
            f" {r['train_h']:8.1f} h {r['eval_episodes']:>8,d} episodes {r['eval_h']:7.1f} h"
            f"  total {r['total_h']:8.1f} h"
        )

    where = cost["device"] or "an unnamed device"
    lines = [f"{cost['runs']} runs; compute estimated from times measured on {where}:"]
    lines += [line(m, r) for m, r in sorted(cost["per_method"].items())]
    lines.append(line("total", cost["total"]))
    if cost["unmeasured"]:
        lines.append(f"  not estimated (no measurement): {', '.join(cost['unmeasured'])}")
    return "\n".join(lines)


@dataclass
class Timings:
    """What a profile's runs cost here: `basis` (what was measured, where), `format(jobs)`
    the estimate's lines, `hours(job)` one run's hours (None: nothing measured on the
    profile's device, `format` then says what to run)."""

    basis: str
    format: Callable[[list[Any]], str]
    hours: Callable[[Any], float | None] | None = None  # None: the job's method not measured


def timings(profile: str, results: str | Path | None = None) -> Timings:
    """Return the Timings of `profile`: this machine's finished runs of it (on a GPU for a
    full-scale profile), else a `latency --train` measurement on its device, else none."""
    full = load_profile(profile).full_scale
    cal = calibrate(results, device="cuda" if full else None)
    own = any(p == profile for _m, p in cal.step_s)
    if own or (not full and cal.step_s):  # else runs of a profile with the same step
        unit = "GPU hours" if full else "single-thread hours"
        alike = "" if own else f" (none of {profile}: of profiles computing the same step)"
        return Timings(
            f"{cal.runs} finished runs here{' on a GPU' if full else ''}{alike}",
            lambda jobs: format_estimate(estimate(jobs, cal), cal, unit),
            lambda job: _hours(estimate([job], cal), "uncalibrated"),
        )
    size = "paper" if full else "cpu"
    pattern = f"{'cuda' if full else '*'}_{size}.json"
    found = sorted((results_root(results) / "latency").glob(pattern))
    rows = [r for r in (read_json(found[-1]) if found else []) if r.get("train_step_ms")]
    if not rows:
        gpu = " --device cuda` on a GPU node (or `make gpu-check`)" if full else "`"
        hint = (
            f"cost: no {'GPU ' if full else ''}timings for the {profile} profile yet (no run of "
            f"it finished here{' on a GPU' if full else ''}, no latency --train measurement): "
            f"run `mp1bench latency --size {size} --train{gpu} first to estimate compute"
        )
        return Timings("nothing measured", lambda _jobs: hint)

    def cost(jobs: list[Any]) -> dict[str, Any]:
        return estimate_sweep_cost(
            jobs,
            {r["method"]: r["train_step_ms"] for r in rows},
            {r["method"]: episode_seconds(r["median_ms"], 3, ENV_STEP_MS) for r in rows},
            lambda j: math.ceil(j.spec.train["n_demos"] * 200 / j.spec.train["batch_size"]),
            device=rows[0].get("device_name", ""),
        )

    return Timings(
        f"latency --train on {rows[0].get('device_name') or rows[0].get('device')}",
        lambda jobs: format_sweep_cost(cost(jobs)),
        lambda job: _hours(cost([job]), "unmeasured"),
    )


def _hours(cost: Mapping[str, Any], unknown: str) -> float | None:
    """Return an estimate's total hours, None when its method had no timing (`unknown`)."""
    return None if cost[unknown] else cost["total"]["total_h"]


def describe(profile: str, jobs: list[Any], results: str | Path | None = None) -> str:
    """Return the compute estimate of `jobs` at `profile` (see `timings`)."""
    return timings(profile, results).format(jobs)


#: Slurm time limit = the longest run's estimate x MARGIN + SETUP_MIN (demos, envs, start-up).
MARGIN = 1.5
SETUP_MIN = 15


def time_limit(jobs: list[Any], results: str | Path | None = None) -> tuple[int | None, str]:
    """Return (minutes, basis) of a Slurm time limit that fits every training job of `jobs`:
    the longest one's estimate (`timings`) x MARGIN + SETUP_MIN; (None, why) when a profile
    of them has no timings on its device yet."""
    longest, sources = 0.0, []
    for profile in sorted({j.spec.profile for j in jobs}):
        t = timings(profile, results)
        if t.hours is None:
            return None, f"no timings for the {profile} profile on its device yet"
        costs: dict[tuple[str, ...], float] = {}
        for job in (j for j in jobs if j.spec.profile == profile and not j.runtime):
            train = json.dumps(dict(job.spec.train), sort_keys=True)
            key = (job.spec.method, job.spec.task, train)  # seeds of one cell cost the same
            if key not in costs:
                hours = t.hours(job)
                if hours is None:
                    return None, f"no timings of {job.spec.method} at the {profile} profile yet"
                costs[key] = hours
        longest = max([longest, *costs.values()])
        sources.append(t.basis)
    minutes = math.ceil(longest * 60 * MARGIN + SETUP_MIN)
    return (
        minutes,
        f"longest run {longest:.2f} h x {MARGIN} + {SETUP_MIN} min; {', '.join(sources)}",
    )
