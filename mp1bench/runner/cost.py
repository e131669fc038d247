"""What a sweep will cost, calibrated on the runs this machine has already finished.

A finished run's records say how long it trained (`wall_s` less the evaluations' `eval_s`)
for how many steps, and how long its evaluations took for how many environment steps. Per
method and profile that gives seconds per training step and per evaluation env step (policy
calls, env steps and renders together); a job's estimate is its training steps times the first
plus its evaluation env steps times the second. Evaluation env steps per episode are those the
same method measured on the same task where it has run (episodes stop at their success), else
the method's mean over its other tasks, else the full episode length.

The calibration itself (seconds per step, by training-step code) is `runner.calibrate`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mp1bench.config import TrainConfig, apply_overrides
from mp1bench.files import read_json
from mp1bench.profiles import load_profile
from mp1bench.records.layout import results_root
from mp1bench.runner.calibrate import (  # re-exported: the cost model's public names
    STEP_RATIO as STEP_RATIO,
)
from mp1bench.runner.calibrate import Calibration as Calibration
from mp1bench.runner.calibrate import calibrate as calibrate
from mp1bench.runner.calibrate import step_ratio as step_ratio
from mp1bench.runner.calibrate import step_size as step_size
from mp1bench.train import eval_epochs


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
