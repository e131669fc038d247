"""Evaluation envs stepped in parallel worker processes (`train.eval_workers`): each worker
holds some of the lockstep envs and runs a whole action chunk per request, so K episodes step
on up to K cores while the policy waits once per chunk. The per-episode results are those of
the in-process envs: the same envs, seeds and actions, stepped by the same `step_chunk`.

A worker ignores Ctrl-C (the evaluating process, which records it, finishes the evaluation and
closes the workers); a worker that is gone (killed, crashed, stopped by SIGTERM) raises
WorkerLost in the evaluating process, never an OSError (which the CLI would read as a closed
stdout)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

StepOutcome = tuple[
    Any, float, bool, bool, bool
]  # obs (None: not rendered), reward, term, trunc, success


PIPE_BROKEN = (EOFError, BrokenPipeError, ConnectionResetError)
"""What a worker's end of the pipe raises once the worker is gone."""


class WorkerLost(RuntimeError):
    """An evaluation worker is gone (killed, crashed or stopped by a signal): its pipe broke."""


def step_chunk(
    env: Any, chunk: np.ndarray, read_last: int, stop_on_success: bool, remaining: int
) -> list[StepOutcome]:
    """Step `env` through the actions of `chunk` and return each step's outcome; only the last
    `read_last` frames are rendered when the env can skip the others (the frames the next
    policy call reads). Stops after a step that ends the episode: terminated, truncated,
    `remaining` steps run, or (with `stop_on_success`) a success."""
    skip = bool(getattr(env, "can_skip_observe", False))
    out: list[StepOutcome] = []
    for i, action in enumerate(chunk):
        read = not skip or i >= len(chunk) - read_last
        obs, reward, terminated, truncated, info = (
            env.step(action) if read else env.step(action, False)
        )
        success = bool(info.get("success", False))
        out.append((obs, float(reward), bool(terminated), bool(truncated), success))
        if terminated or truncated or len(out) >= remaining or (stop_on_success and success):
            break
    return out


@dataclass(frozen=True)
class EnvRecipe:
    """What a worker needs to build one evaluation env (picklable)."""

    task: str
    seed: int
    num_points: int
    episode_length: int = 0  # 0: the task's own


def build_env(recipe: EnvRecipe) -> Any:
    """Return the env of `recipe`, its episode length applied when set."""
    from mp1bench import registry

    suite, _ = registry.find_task(recipe.task)
    env = suite.make_env(recipe.task, recipe.seed, recipe.num_points)
    if recipe.episode_length:
        env.set_episode_length(recipe.episode_length)
    return env


def _serve(conn: Any, recipes: list[EnvRecipe]) -> None:
    """A worker's loop: build its envs, then answer requests until told to close."""
    envs: list[Any] = []
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the evaluating process decides
        envs = [build_env(r) for r in recipes]
        conn.send(
            (
                "ok",
                [
                    (
                        getattr(e, "episode_length", None),
                        bool(getattr(e, "can_skip_observe", False)),
                    )
                    for e in envs
                ],
            )
        )
        while True:
            op, idx, args = conn.recv()
            if op == "close":
                break
            env = envs[idx]
            if op == "reset":
                result: Any = env.reset(seed=args)
            elif op == "chunk":
                result = step_chunk(env, *args)
            elif op == "render":
                result = env.render_rgb()
            else:
                raise ValueError(f"unknown request {op!r}")
            conn.send(("ok", result))
    except (KeyboardInterrupt, EOFError):
        pass
    except BaseException as exc:  # sent to the evaluating process, which raises it
        with contextlib.suppress(BrokenPipeError, OSError):
            conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
    finally:
        for env in envs:
            with contextlib.suppress(Exception):
                env.close()
        conn.close()


class _Worker:
    """One worker process and its end of the pipe."""

    def __init__(self, ctx: Any, recipes: list[EnvRecipe]) -> None:
        self.open_envs = len(recipes)
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, recipes), daemon=True)
        self.proc.start()
        child.close()

    def request(self, op: str, idx: int, args: Any = None) -> None:
        try:
            self.conn.send((op, idx, args))
        except PIPE_BROKEN as exc:
            raise self.lost() from exc

    def answer(self) -> Any:
        try:
            status, value = self.conn.recv()
        except PIPE_BROKEN as exc:
            raise self.lost() from exc
        if status == "error":
            raise RuntimeError(f"evaluation worker failed: {value}")
        return value

    def lost(self) -> WorkerLost:
        """Return the error that says this worker is gone and how it ended."""
        self.proc.join(timeout=1)
        code = self.proc.exitcode
        if code is None:
            how = "its pipe broke"
        elif code < 0:
            try:
                how = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"killed by signal {-code}"
        else:
            how = f"exit code {code}"
        return WorkerLost(f"evaluation worker pid {self.proc.pid} is gone ({how})")

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.conn.send(("close", 0, None))
        self.proc.join(timeout=30)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class RemoteEnv:
    """An evaluation env that lives in a worker process (the rollout's view of it)."""

    def __init__(self, worker: _Worker, idx: int, episode_length: int | None, skip: bool) -> None:
        self.worker, self.idx = worker, idx
        self.episode_length = episode_length
        self.can_skip_observe = skip

    def reset(self, seed: int | None = None) -> Any:
        self.worker.request("reset", self.idx, seed)
        return self.worker.answer()

    def render_rgb(self) -> np.ndarray:
        self.worker.request("render", self.idx)
        return self.worker.answer()

    def submit_chunk(self, *args: Any) -> None:
        """Send a chunk to the worker (`step_chunk`'s arguments after the env); its outcomes
        are read with `chunk_outcomes`, in the order the chunks were sent."""
        self.worker.request("chunk", self.idx, args)

    def chunk_outcomes(self) -> list[StepOutcome]:
        return self.worker.answer()

    def close(self) -> None:
        """Close the worker once its last env is closed."""
        self.worker.open_envs -= 1
        if self.worker.open_envs == 0:
            self.worker.close()


def make_remote_envs(recipes: Sequence[EnvRecipe], workers: int) -> list[RemoteEnv]:
    """Return one RemoteEnv per recipe, dealt over `workers` spawned processes (env i to worker
    i mod workers); the workers build their envs in parallel."""
    ctx = mp.get_context("spawn")  # a fresh process: no GL context or torch threads inherited
    n = max(1, min(workers, len(recipes)))
    groups = [[i for i in range(len(recipes)) if i % n == w] for w in range(n)]
    pool = [_Worker(ctx, [recipes[i] for i in g]) for g in groups]
    envs: list[RemoteEnv | None] = [None] * len(recipes)
    try:
        for worker, group in zip(pool, groups):
            for slot, (i, (length, skip)) in enumerate(zip(group, worker.answer())):
                envs[i] = RemoteEnv(worker, slot, length, skip)
    except BaseException:
        for worker in pool:
            worker.close()
        raise
    return [e for e in envs if e is not None]
