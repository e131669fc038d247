"""Rollouts of a policy in a task's env (success per episode) and honest latency measurement."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

ActFn = Callable[[dict[str, torch.Tensor]], torch.Tensor]


@dataclass
class EvalResult:
    """Outcome of an evaluation: one entry per episode, and per-call inference times."""

    success: list[bool | float] = field(default_factory=list)  # a float: a released-rule mean
    reward: list[float] = field(default_factory=list)
    infer_ms: list[float] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        """Return the fraction of successful episodes."""
        return float(np.mean(self.success)) if self.success else float("nan")

    def record(self) -> dict[str, Any]:
        """Return the JSON-able summary stored in evals.jsonl."""
        ms = np.asarray(self.infer_ms[1:] or self.infer_ms)  # the first call warms up
        return {
            "success": [s if isinstance(s, bool) else float(s) for s in self.success],
            "success_rate": self.success_rate,
            "seeds": list(self.seeds),
            "mean_reward": float(np.mean(self.reward)) if self.reward else float("nan"),
            "infer_ms_mean": float(ms.mean()) if ms.size else float("nan"),
            "infer_ms_median": float(np.median(ms)) if ms.size else float("nan"),
            "infer_ms_iqr": (
                float(np.percentile(ms, 75) - np.percentile(ms, 25)) if ms.size else float("nan")
            ),
        }


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def stack_history(history: Sequence[dict[str, np.ndarray]], device: torch.device) -> dict:
    """Return a batch of one observation window {key: (1, To, ...)} from a list of obs."""
    return {
        key: torch.as_tensor(np.stack([o[key] for o in history]), device=device)[None]
        for key in history[0]
    }


def rollout(
    env: Any,
    act: ActFn,
    seeds: Sequence[int],
    n_obs_steps: int,
    success_rule: str,
    device: torch.device | str = "cpu",
    max_steps: int | None = None,
    progress: bool = False,
    desc: str = "eval",
    tail: int | None = None,
) -> EvalResult:
    """Run one episode per seed and return what happened.

    `act(obs_window)` maps {key: (1, To, ...)} tensors to actions (1, n, Da) that are executed
    in order (an action chunk). Success is "any" (success at any step) or "final" (at the last
    step). With `tail` (the released runners' view, tail = n_obs_steps) only the last `tail`
    steps before each policy call and the episode's end are looked at: "any" is a success in
    any such tail, "final" the mean over the episode's last tail (a float). Inference is timed
    around `act` with CUDA synchronisation.
    """
    device = torch.device(device)
    result = EvalResult()
    for seed in tqdm(seeds, desc=desc, unit="ep", disable=not progress, leave=False):
        obs, info = env.reset(seed=int(seed))
        history: deque = deque([obs] * n_obs_steps, maxlen=n_obs_steps)
        total, ever, last, steps, done = 0.0, False, False, 0, False
        recent: deque = deque(maxlen=tail or 1)
        limit = max_steps or getattr(env, "episode_length", 10**9)
        while not done and steps < limit:
            _sync(device)
            start = time.perf_counter()
            actions = act(stack_history(list(history), device))
            _sync(device)
            result.infer_ms.append((time.perf_counter() - start) * 1e3)
            for a in actions[0].detach().cpu().numpy():
                obs, reward, terminated, truncated, info = env.step(a)
                history.append(obs)
                total += float(reward)
                last = bool(info.get("success", False))
                recent.append(last)
                ever = ever or (last and tail is None)
                steps += 1
                done = terminated or truncated or steps >= limit
                if done:
                    break
            if tail is not None:  # what the released MultiStepWrapper hands its runner
                ever = ever or any(recent)
        if tail is not None and success_rule != "any":
            result.success.append(float(np.mean(recent)) if recent else 0.0)
        else:
            result.success.append(ever if success_rule == "any" else last)
        result.reward.append(total)
        result.seeds.append(int(seed))
    return result


def expert_actor(env: Any, expert: Callable) -> ActFn:
    """Return an `act` function that ignores the window and asks the suite's expert (for tests
    of the rollout machinery: one action per call)."""

    def act(_obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.as_tensor(np.asarray(expert(env, None), dtype=np.float32))[None, None]

    return act


def time_calls(fn: Callable[[], Any], device: torch.device, warmup: int, reps: int) -> np.ndarray:
    """Return `reps` wall times (ms) of `fn()` after `warmup` untimed calls, synchronised."""
    for _ in range(warmup):
        fn()
    _sync(device)
    out = np.empty(reps)
    for i in range(reps):
        _sync(device)
        start = time.perf_counter()
        fn()
        _sync(device)
        out[i] = (time.perf_counter() - start) * 1e3
    return out
