"""How rough are the expert demos, and do their episodes hold their success? The experts are
rolled on the demo seeds demo generation tries first (`demo_seed(seed, e)`), recording every
action and every step's success, and each task's actions are measured against Meta-World's
scripted experts, whose demos every method learns from:

- `step change / sd`: the mean step-to-step action change over the action's spread (both per joint,
  then the mean over joints); about 0.1 for a smooth signal, 1.13 for white noise;
- `lag-1 r`: the lag-1 autocorrelation of each joint's actions (1 smooth, 0 white noise);
- `first success`: the median first step with success; `held`: the share of the steps after
  the first success that are successes too; `success at the end`: episodes whose last step is
  one; `drifted`: episodes with a success that do not end in one.

    python benchmarks/adroit_demos.py --tasks adroit-door adroit-pen door-open --n 10 \
        --out results/adroit/demo_roughness.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np


def roll(task: str, episode: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Return (actions (T, Da), per-step success (T,)) of the expert's episode `episode`."""
    from mp1bench.data.demos import demo_seed, record_episode
    from mp1bench.registry import find_task

    suite, info = find_task(task)
    env_seed = demo_seed(seed, episode)
    env = suite.make_env(info.name, env_seed, 128)
    steps: list[bool] = []
    try:
        frames, _, _ = record_episode(
            env, suite.expert(info.name), env_seed, info.episode_length,
            on_step=lambda _step, step_info: steps.append(bool(step_info.get("success"))),
        )  # fmt: skip
    finally:
        env.close()
    return frames["action"], np.asarray(steps, dtype=bool)


def smoothness(actions: np.ndarray) -> tuple[float, float]:
    """Return (mean |da| / sd, mean lag-1 autocorrelation) over the joints that move."""
    sd = actions.std(axis=0)
    moving = sd > 1e-6
    a = actions[:, moving]
    change = np.abs(np.diff(a, axis=0)).mean(axis=0) / sd[moving]
    centred = a - a.mean(axis=0)
    lag1 = (centred[1:] * centred[:-1]).sum(axis=0) / (centred**2).sum(axis=0)
    return float(change.mean()), float(lag1.mean())


def holding(success: np.ndarray) -> tuple[int | None, float | None, bool]:
    """Return (first success step, share of later steps successful, success at the end)."""
    hits = np.flatnonzero(success)
    if not len(hits):
        return None, None, bool(success[-1]) if len(success) else False
    first = int(hits[0])
    return first + 1, float(success[first:].mean()), bool(success[-1])


def summarise(task: str, episodes: list[tuple[np.ndarray, np.ndarray]], seconds: float) -> dict:
    """Return one table row of a task's episodes."""
    rough = np.array([smoothness(a) for a, _ in episodes])
    held = [holding(s) for _, s in episodes]
    firsts = [f for f, _, _ in held if f is not None]
    shares = [h for _, h, _ in held if h is not None]
    ended = sum(end for _, _, end in held)
    return {
        "task": task,
        "episodes": len(episodes),
        "steps": int(np.median([len(s) for _, s in episodes])),
        "step change / sd": f"{rough[:, 0].mean():.2f}",
        "lag-1 r": f"{rough[:, 1].mean():.2f}",
        "first success": f"{np.median(firsts):.0f}" if firsts else "-",
        "held": f"{np.mean(shares):.2f}" if shares else "-",
        "success at the end": f"{ended}/{len(episodes)}",
        "drifted": f"{sum(f is not None and not end for f, _, end in held)}/{len(episodes)}",
        "s / episode": f"{seconds / len(episodes):.0f}",
    }


def table(rows: list[dict[str, Any]]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["adroit-door", "adroit-pen", "door-open"])
    parser.add_argument("--n", type=int, default=10, help="episodes per task")
    parser.add_argument("--out", type=Path, help="also write the Markdown here")
    args = parser.parse_args()
    rows = []
    for task in args.tasks:
        start = time.perf_counter()
        episodes = [roll(task, e) for e in range(args.n)]
        rows.append(summarise(task, episodes, time.perf_counter() - start))
        print(table(rows[-1:]), flush=True)
    text = (
        f"# Expert demos: roughness and held success\n\n{table(rows)}\n\n"
        f"`python benchmarks/adroit_demos.py --tasks {' '.join(args.tasks)} --n {args.n}`, "
        f"{time.strftime('%Y-%m-%d')}: the experts' first {args.n} demo seeds per task "
        "(the seeds demo generation tries first: rejected attempts included).\n"
    )
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
