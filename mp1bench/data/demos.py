"""Expert demonstrations: roll out a suite's expert, keep successful episodes, store them.

The seed scheme (demo seeds even, evaluation seeds odd) and the store paths are
`data.seeds`.
"""

from __future__ import annotations

import fcntl
import logging
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from mp1bench.data.reuse import Episodes, sibling_episodes
from mp1bench.data.seeds import ATTEMPTS_PER_SEED as ATTEMPTS_PER_SEED  # re-exported
from mp1bench.data.seeds import data_root as data_root
from mp1bench.data.seeds import demo_path as demo_path
from mp1bench.data.seeds import demo_seed as demo_seed
from mp1bench.data.seeds import eval_seed as eval_seed
from mp1bench.data.store import check_store, read_store, remove_stale_temporaries, write_store
from mp1bench.errors import UserError
from mp1bench.registry import find_task

log = logging.getLogger(__name__)

GENERATOR_VERSION = 2  # bump when demo generation changes what it writes
# 2: stores carry the suite version and the task settings, checked whenever a store is opened
MIN_SUCCESS_STEPS = 5  # an episode is kept if info["success"] holds on at least this many steps
# ... and, for tasks whose success_rule is "final", only if it also holds on the last step


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("metaworld", "mujoco", "gymnasium", "gymnasium-robotics", "mp1bench"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            continue
    return out


def store_attrs(generator: str, suite: Any, info: Any, points: int, seed: int) -> dict[str, Any]:
    """Return the attributes every demo store carries: who wrote it with which env versions,
    the task, and how it was observed (points, episode length, camera, crop box)."""
    return {
        "generator": generator,
        "generator_version": GENERATOR_VERSION,
        "env_versions": _versions(),
        "suite": suite.name,
        "task": info.name,
        "base_seed": seed,
        "success_rule": info.success_rule,
        "points": points,
        "episode_length": info.episode_length,
        "camera": info.camera,
        "camera_pos": info.extra.get("camera_pos"),
        "crop_min": list(info.crop_min),
        "crop_max": list(info.crop_max),
        "suite_version": int(getattr(suite, "version", 1)),
        "task_settings": info.settings(),
    }


def stale_reason(attrs: dict[str, Any], suite: Any, info: Any) -> str | None:
    """Return why a demo store with attributes `attrs` no longer matches what the generator,
    the suite and the task's settings would write today, or None if it still does."""
    now = {
        "generator_version": GENERATOR_VERSION,
        "suite_version": int(getattr(suite, "version", 1)),
        "task_settings": info.settings(),
    }
    for key, value in now.items():
        if attrs.get(key) != value:
            if key == "task_settings" and isinstance(attrs.get(key), dict):
                old = attrs[key]
                diff = sorted(k for k in set(old) | set(value) if old.get(k) != value.get(k))
                return f"its task settings differ in {', '.join(diff)}"
            return f"it has {key} {attrs.get(key)!r}, the current one is {value!r}"
    return None


def record_episode(
    env: Any, expert: Any, env_seed: int, length: int, on_step: Any = None
) -> tuple[dict[str, np.ndarray], int, bool]:
    """Roll out `expert` for up to `length` steps from `env.reset(seed=env_seed)`.

    Returns ({"point_cloud", "agent_pos", "action"} stacked over the steps, number of steps
    on which info["success"] was true, whether it was true on the last step). `on_step(step,
    info)`, when given, is called after every step (1, 2, ...).
    """
    obs, _ = env.reset(seed=env_seed)
    frames: dict[str, list[np.ndarray]] = {"point_cloud": [], "agent_pos": [], "action": []}
    successes, last = 0, False
    for _ in range(length):
        action = np.asarray(expert(env, obs), dtype=np.float32)
        frames["point_cloud"].append(obs["point_cloud"])
        frames["agent_pos"].append(obs["agent_pos"])
        frames["action"].append(action)
        obs, _, terminated, truncated, info = env.step(action)
        last = bool(info.get("success", False))
        successes += last
        if on_step is not None:
            on_step(len(frames["action"]), info)
        if terminated or truncated:
            break
    return {k: np.stack(v).astype(np.float32) for k, v in frames.items()}, successes, last


def keep_episode(successes: int, last_success: bool, success_rule: str) -> bool:
    """Return whether a demo episode is kept: at least MIN_SUCCESS_STEPS successful steps, and
    for success_rule "final" a successful last step as well."""
    return successes >= MIN_SUCCESS_STEPS and (success_rule != "final" or last_success)


class DemosStopped(RuntimeError):
    """A signal asked demo generation to stop; it stopped between episodes, wrote nothing."""


def generate_demos(
    task: str,
    n: int,
    points: int,
    seed: int,
    root: str | Path | None = None,
    progress: bool = True,
    stop: Mapping[str, Any] | None = None,
) -> Path:
    """Return the path of a store of `n` successful expert episodes of `task`, generating it
    if absent (an existing complete store is reused as is).

    Writes <root>/<suite>/<task>/n{n}_p{points}_s{seed}.zarr (see `demo_path`); `points`
    should be the point count evaluation uses. Raises UserError for an unknown task, a
    corrupt existing store (left untouched), or when fewer than n of 3n + 10 attempts succeed;
    DemosStopped when `stop` (`host.stop_signals`'s flag) is set before an episode.
    """
    if n < 1 or points < 1:
        raise UserError(f"need n >= 1 and points >= 1, got n={n}, points={points}")
    suite, info = find_task(task)
    task = info.name  # canonical: an alias stores under its task's name
    path = demo_path(suite.name, task, n, points, seed, root)
    remove_stale_temporaries(path.parent)  # writes killed mid-way leave their .tmp/ folders
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = _exclusive(path.with_name(path.name + ".lock"))
        lock.__enter__()  # one writer; others wait, then reuse
    except OSError as exc:  # a read-only data root: a complete, current store is still usable
        if not path.exists():
            raise UserError(f"cannot write demos under {path.parent}: {exc.strerror}") from exc
        if _reusable(suite, info, path, n, points) is not None:
            raise UserError(f"demo store {path} is stale and {path.parent} is read-only") from exc
        return path
    try:
        return _generate_locked(suite, info, task, path, n, points, seed, progress, stop)
    finally:
        lock.__exit__(None, None, None)


def _remove_store(path: Path) -> None:
    """Delete a stale store: renamed aside first, so a crash never leaves half of one."""
    import shutil

    if path.is_symlink():  # a store linked from elsewhere: drop the link, never its target
        path.unlink()
        return
    aside = path.with_name(f".stale-{os.getpid()}-{path.name}")
    os.replace(path, aside)
    shutil.rmtree(aside)


@contextmanager
def _exclusive(lock_path: Path) -> Iterator[None]:
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _reusable(
    suite: Any, info: Any, path: Path, n: int, points: int, store: Any = None
) -> str | None:
    """Return None if the store at `path` (`store`, when already read) is complete, current
    and matches its name (n episodes of `points` points, the task's dims, finite values),
    else why it is stale. Raises UserError for a corrupt or mismatched store (which is never
    regenerated silently)."""
    try:
        store = store if store is not None else read_store(path)
    except UserError as exc:
        raise UserError(f"{exc}; delete it to regenerate the demos") from exc
    if store.n_episodes != n:
        raise UserError(f"demo store {path} holds {store.n_episodes} episodes, expected {n}")
    check_store(store, points, info.agent_pos_dim, info.action_dim)
    return stale_reason(store.attrs, suite, info)


def _generate_locked(
    suite: Any,
    info: Any,
    task: str,
    path: Path,
    n: int,
    points: int,
    seed: int,
    progress: bool,
    stop: Mapping[str, Any] | None,
) -> Path:
    if path.exists():
        reason = _reusable(suite, info, path, n, points)
        if reason is None:
            log.info("reusing demos %s", path)
            return path
        attrs = read_store(path).attrs
        if attrs.get("generator") != "mp1bench.data.demos":  # an import: not ours to redo
            raise UserError(f"demo store {path} is stale ({reason}); import it again")
        log.warning("demo store %s is stale (%s); regenerating it", path, reason)
        _remove_store(path)
    start = sibling_episodes(
        path, n, seed, lambda other, m, store: _reusable(suite, info, other, m, points, store)
    )
    episodes, kept, steps, tried = _expert_episodes(
        suite, info, task, n, points, seed, progress, stop, start
    )
    if len(episodes) < n:
        raise UserError(
            f"the {task!r} expert succeeded in only {len(episodes)} of {len(tried)} episodes "
            f"(needed {n}); try a smaller n or another seed"
        )
    attrs = {
        **store_attrs("mp1bench.data.demos", suite, info, points, seed),
        "seeds": kept,
        "attempted_seeds": tried,
        "success": [True] * n,
        "success_steps": steps,
        "min_success_steps": MIN_SUCCESS_STEPS,
        "seed_scheme": "demo seeds 2*(seed*100000+attempt) (even); eval seeds odd",
    }
    return write_store(path, episodes, attrs)


def _expert_episodes(
    suite: Any,
    info: Any,
    task: str,
    n: int,
    points: int,
    seed: int,
    progress: bool,
    stop: Mapping[str, Any] | None = None,
    start: Episodes | None = None,
) -> Episodes:
    """Roll the expert on demo seeds until n episodes are kept or 3n + 10 are tried, going on
    from `start`'s attempts when given; return (kept episodes, their seeds, their
    success-step counts, every seed tried). Raises DemosStopped when `stop` is set before an
    episode."""
    episodes, kept, steps, tried = start or ([], [], [], [])
    if len(episodes) == n:
        return episodes, kept, steps, tried
    env = suite.make_env(task, demo_seed(seed, 0), points)
    expert = suite.expert(task)
    bar = tqdm(total=n, initial=len(episodes), desc=f"demos {task}", unit="ep",
               disable=not progress)  # fmt: skip
    try:
        for attempt in range(len(tried), 3 * n + 10):
            if len(episodes) == n:
                break
            if stop:
                raise DemosStopped(f"signal {stop.get('signal')} during {task}'s demos")
            env_seed = demo_seed(seed, attempt)
            tried.append(env_seed)
            episode, successes, last = record_episode(env, expert, env_seed, info.episode_length)
            if keep_episode(successes, last, info.success_rule):
                episodes.append(episode)
                kept.append(env_seed)
                steps.append(successes)
                bar.update(1)
            else:
                log.info(
                    "%s: seed %d rejected (%d success steps, last step %s)",
                    task,
                    env_seed,
                    successes,
                    "succeeded" if last else "failed",
                )
            bar.set_postfix(kept=len(episodes), rejected=len(tried) - len(episodes))
    finally:
        bar.close()
        env.close()
    return episodes, kept, steps, tried
