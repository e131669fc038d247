"""Rollouts of a policy in a task's envs: K episodes in lockstep, per-episode noise, success
rules, early stop, and honest (batch-1, synchronised) latency."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from mp1bench.errors import UserError
from mp1bench.evaluate.timing import time_calls as time_calls  # re-exported
from mp1bench.evaluate.timing import timed as _timed
from mp1bench.evaluate.workers import StepOutcome, step_chunk
from mp1bench.video import EpisodeVideo

ActFn = Callable[[dict[str, torch.Tensor], Sequence[torch.Generator]], torch.Tensor]


@dataclass
class EvalResult:
    """Outcome of an evaluation: one entry per episode, and per-call inference times.

    `success_step` is the 1-based step at which an episode's success was decided (None if it
    never succeeded); `steps` the steps it ran (fewer than the episode length when it stopped at
    its success); `reward` the reward summed over the steps it ran."""

    success: list[bool | float] = field(default_factory=list)  # a float: a released-rule mean
    reward: list[float] = field(default_factory=list)
    infer_ms: list[float] = field(default_factory=list)
    infer_ms_batch: list[float] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)
    success_step: list[int | None] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)
    videos: list[Any] = field(default_factory=list)  # EpisodeVideo of the first `video` episodes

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
            "success_step": list(self.success_step),
            "steps": list(self.steps),
            "mean_reward": float(np.mean(self.reward)) if self.reward else float("nan"),
            "infer_ms_mean": float(ms.mean()) if ms.size else float("nan"),
            "infer_ms_median": float(np.median(ms)) if ms.size else float("nan"),
            "infer_ms_iqr": (
                float(np.percentile(ms, 75) - np.percentile(ms, 25)) if ms.size else float("nan")
            ),
            "infer_ms_batch_median": (
                float(np.median(self.infer_ms_batch)) if self.infer_ms_batch else None
            ),
        }


def stack_history(history: Sequence[dict[str, np.ndarray]], device: torch.device) -> dict:
    """Return a batch of one observation window {key: (1, To, ...)} from a list of obs."""
    return {
        key: torch.as_tensor(np.stack([o[key] for o in history]), device=device)[None]
        for key in history[0]
    }


def episode_generator(seed: int) -> torch.Generator:
    """Return the CPU generator of an evaluation episode's policy noise, seeded from its env
    seed: an episode's outcome never depends on the episodes evaluated before it."""
    return torch.Generator().manual_seed(int(seed))


@dataclass
class _Episode:
    """The running state of one evaluation episode."""

    env: Any
    seed: int
    history: deque
    tail: int | None
    recent: deque
    generator: torch.Generator
    reward: float = 0.0
    ever: bool = False
    last: bool = False
    steps: int = 0
    success_step: int | None = None
    done: bool = False
    video: Any = None  # an EpisodeVideo while this episode is recorded

    def record_step(self, reward: float, success: bool) -> None:
        self.reward += reward
        self.last = success
        self.recent.append(success)
        self.steps += 1
        if success and self.tail is None and not self.ever:
            self.ever, self.success_step = True, self.steps

    def end_chunk(self) -> None:
        if self.tail is not None and not self.ever and any(self.recent):
            self.ever, self.success_step = True, self.steps  # the released runners' view


LATENCY_CALLS = 30  # batch-1 calls timed per evaluation beside batched ones (ms / chunk)


def rollout(
    envs: Any,
    act: ActFn,
    seeds: Sequence[int],
    n_obs_steps: int,
    success_rule: str,
    device: torch.device | str = "cpu",
    max_steps: int | None = None,
    progress: bool = False,
    desc: str = "eval",
    tail: int | None = None,
    early_stop: bool = True,
    video: int = 0,
    action_dim: int | None = None,
) -> EvalResult:
    """Run one episode per seed and return what happened.

    `envs` is one env, or a list of K envs that run K episodes in lockstep with one batched
    policy call per action chunk. `act(window, generators)` maps {key: (k, To, ...)} tensors
    to actions (k, n, Da), executed in order (an action chunk), episode i drawing its noise
    from generators[i], its own (`episode_generator`): an episode's outcome does not depend on
    the episodes before it. Success is "any" (success at any step) or "final" (at the last
    step). With `tail` (the released runners' view, tail = n_obs_steps) only the last `tail`
    steps before each policy call and the episode's end are looked at: "any" is a success in
    any such tail, "final" the mean over the episode's last tail (a float). Under "any" an
    episode stops once its success is decided (`early_stop`); never under "final". An env whose
    `step` takes `observe=False` skips rendering the frames the policy will not read.
    `infer_ms` times batch-1 calls with CUDA synchronisation (with K > 1, LATENCY_CALLS extra
    batch-1 calls beside the batched ones); `infer_ms_batch` the batched calls. The first
    `video` episodes keep, per policy call, the env's RGB image (`render_rgb()`) and the
    cloud the policy saw, in `result.videos`.
    """
    device = torch.device(device)
    envs = list(envs) if isinstance(envs, list | tuple) else [envs]
    result = EvalResult()
    bar = tqdm(total=len(seeds), desc=desc, unit="ep", disable=not progress, leave=False)
    for first in range(0, len(seeds), len(envs)):
        group = [int(s) for s in seeds[first : first + len(envs)]]
        episodes = [_start(env, seed, n_obs_steps, tail) for env, seed in zip(envs, group)]
        for j, ep in enumerate(episodes):
            if first + j < video:
                ep.video = EpisodeVideo(ep.seed)
                result.videos.append(ep.video)
        while active := [ep for ep in episodes if not ep.done]:
            for ep in active:
                if ep.video is not None:
                    ep.video.add(ep.steps, ep.env.render_rgb(), ep.history[-1]["point_cloud"])
            actions = _act(act, active, device, result, len(envs) > 1, action_dim)
            _run_chunks(active, actions, n_obs_steps, success_rule, early_stop, max_steps)
            bar.update(sum(ep.done for ep in active))
        for ep in episodes:
            _finish(ep, result, success_rule)
    bar.close()
    return result


def _start(env: Any, seed: int, n_obs_steps: int, tail: int | None) -> _Episode:
    obs, _ = env.reset(seed=seed)
    history = deque([obs] * n_obs_steps, maxlen=n_obs_steps)
    return _Episode(env, seed, history, tail, deque(maxlen=tail or 1), episode_generator(seed))


def _act(
    act: ActFn,
    active: list[_Episode],
    device: torch.device,
    result: EvalResult,
    batched: bool,
    action_dim: int | None = None,
) -> np.ndarray:
    """One policy call for every active episode; times it (and a batch-1 call beside it)."""
    windows = [stack_history(list(ep.history), device) for ep in active]
    window = {k: torch.cat([w[k] for w in windows]) for k in windows[0]}
    if batched and len(result.infer_ms) < LATENCY_CALLS:  # latency stays a batch-1 figure
        scratch = torch.Generator().manual_seed(0)
        result.infer_ms.append(_timed(lambda: act(windows[0], [scratch]), device)[1])
    actions, ms = _timed(lambda: act(window, [ep.generator for ep in active]), device)
    (result.infer_ms_batch if batched else result.infer_ms).append(ms)
    return check_actions(actions, len(active), action_dim)


def check_actions(actions: Any, batch: int, action_dim: int | None = None) -> np.ndarray:
    """Return the policy's actions for `batch` episodes as an array (batch, n, Da); raise
    UserError (one line) unless they are a tensor of that shape with n >= 1 (Da = action_dim
    when given) and every value finite (a policy's NaN is its bug, never a plain 0%)."""
    shape = tuple(getattr(actions, "shape", ()))
    dim_ok = action_dim is None or (len(shape) == 3 and shape[2] == action_dim)
    if (
        not isinstance(actions, torch.Tensor)
        or len(shape) != 3
        or shape[0] != batch
        or 0 in shape
        or not dim_ok
    ):
        raise UserError(
            f"the policy returned actions of shape {shape} ({type(actions).__name__}) for "
            f"{batch} episodes: expected a tensor (B={batch}, n_action_steps >= 1, "
            f"action_dim{'=' + str(action_dim) if action_dim else ''})"
        )
    out = actions.detach().float().cpu().numpy()
    if not np.isfinite(out).all():
        raise UserError(f"the policy returned non-finite actions ({np.isnan(out).sum()} NaN)")
    return out


def _plan(
    ep: _Episode, n_obs_steps: int, success_rule: str, early_stop: bool, max_steps: int | None
) -> tuple[int, bool, int]:
    """Return `step_chunk`'s (read_last, stop_on_success, remaining) for episode `ep`."""
    limit = max_steps or getattr(ep.env, "episode_length", None) or 10**9
    stop_on_success = early_stop and success_rule == "any" and ep.tail is None
    return n_obs_steps, stop_on_success, limit - ep.steps


def _run_chunks(
    active: list[_Episode],
    actions: np.ndarray,
    n_obs_steps: int,
    success_rule: str,
    early_stop: bool,
    max_steps: int | None,
) -> None:
    """Step every active episode through its action chunk: envs in worker processes all at
    once (`submit_chunk`), in-process envs one after another; the outcomes are applied in
    episode order either way."""
    plans = [_plan(ep, n_obs_steps, success_rule, early_stop, max_steps) for ep in active]
    remote = [hasattr(ep.env, "submit_chunk") for ep in active]
    for ep, chunk, plan, far in zip(active, actions, plans, remote):
        if far:
            ep.env.submit_chunk(chunk, *plan)
    for ep, chunk, plan, far in zip(active, actions, plans, remote):
        outcomes = ep.env.chunk_outcomes() if far else step_chunk(ep.env, chunk, *plan)
        _apply(ep, outcomes, success_rule, early_stop, plan[2])


def _apply(
    ep: _Episode, outcomes: list[StepOutcome], success_rule: str, early_stop: bool, remaining: int
) -> None:
    stop_early = early_stop and success_rule == "any"
    for i, (obs, reward, terminated, truncated, success) in enumerate(outcomes):
        ep.history.append(obs)
        ep.record_step(reward, success)
        ep.done = terminated or truncated or i + 1 >= remaining or (stop_early and ep.ever)
    ep.end_chunk()
    ep.done = ep.done or (stop_early and ep.ever)


def _finish(ep: _Episode, result: EvalResult, success_rule: str) -> None:
    if ep.tail is not None and success_rule != "any":
        success: bool | float = float(np.mean(ep.recent)) if ep.recent else 0.0
    else:
        success = ep.ever if success_rule == "any" else ep.last
    result.success.append(success)
    result.reward.append(ep.reward)
    result.seeds.append(ep.seed)
    # the step of the first success, for an episode that counts as one (a "final" episode
    # that succeeded mid-way and ended failing has none)
    result.success_step.append(ep.success_step if success else None)
    result.steps.append(ep.steps)


def expert_actor(env: Any, expert: Callable) -> ActFn:
    """Return an `act` function that ignores the window and asks the suite's expert (for tests
    of the rollout machinery: one action per call)."""

    def act(_obs: dict[str, torch.Tensor], _gens: Sequence[torch.Generator]) -> torch.Tensor:
        return torch.as_tensor(np.asarray(expert(env, None), dtype=np.float32))[None, None]

    return act
