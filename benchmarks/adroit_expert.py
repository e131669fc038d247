"""How good and how fast is the Adroit MPPI expert? Success rate (the env's goal_achieved at the
last step, the suite's "final" rule) and seconds per episode over N seeded episodes per task,
with the rendering of the point-cloud observation included (as demo generation does).

    python benchmarks/adroit_expert.py --tasks adroit-door adroit-hammer adroit-pen --n 10
        [--samples S] [--horizon H] [--noise-std X] [--temperature T] [--workers 2]

Episode e uses env seed `demo_seed(seed, e)`, the seeds demo generation tries first.
Writes a Markdown table to stdout (and to --out when given)."""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np


def run_episode(task: str, env_seed: int, overrides: dict[str, Any]) -> tuple[bool, float, int]:
    """Return (final-step success, seconds, steps) of one expert episode from `env_seed`."""
    from tasks.adroit import SUITE

    info = SUITE.task_info(task)
    env = SUITE.make_env(task, env_seed, 128)  # the render costs the same at any count
    expert = SUITE.expert(task, **overrides)
    start = time.perf_counter()
    try:
        obs, _ = env.reset(seed=env_seed)
        success, steps = False, 0
        for steps in range(1, info.episode_length + 1):  # noqa: B007
            obs, _, terminated, truncated, step_info = env.step(expert(env, obs))
            success = step_info["success"]
            if terminated or truncated:
                break
    finally:
        env.close()
    return success, time.perf_counter() - start, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["adroit-door", "adroit-hammer", "adroit-pen"])
    ap.add_argument("--n", type=int, default=10, help="episodes per task")
    ap.add_argument("--seed", type=int, default=0, help="base seed of the demo seed scheme")
    ap.add_argument("--samples", type=int, help="override the planner's samples")
    ap.add_argument("--horizon", type=int, help="override the planner's horizon")
    ap.add_argument("--noise-std", type=float, help="override the planner's noise_std")
    ap.add_argument("--temperature", type=float, help="override the planner's temperature")
    ap.add_argument("--workers", type=int, default=1, help="episodes run in parallel")
    ap.add_argument("--out", help="also write the table to this file")
    args = ap.parse_args()

    from mp1bench.data.demos import demo_seed
    from tasks.adroit import SUITE

    overrides = {
        k: v
        for k, v in (
            ("samples", args.samples),
            ("horizon", args.horizon),
            ("noise_std", args.noise_std),
            ("temperature", args.temperature),
        )
        if v is not None
    }
    lines = [
        f"# Adroit MPPI expert ({time.strftime('%Y-%m-%d %H:%M')}, {args.n} episodes per task, "
        f"workers {args.workers}, overrides {overrides or 'none'})",
        "",
        "| task | success | s/episode (mean) | s/episode (max) | failed seeds |",
        "|---|---|---|---|---|",
    ]
    for task in args.tasks:
        name = SUITE.task_info(task).name
        seeds = [demo_seed(args.seed, e) for e in range(args.n)]
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            results = list(pool.map(run_episode, [name] * args.n, seeds, [overrides] * args.n))
        ok = [r[0] for r in results]
        secs = np.array([r[1] for r in results])
        failed = [s for s, good in zip(seeds, ok) if not good]
        lines.append(
            f"| {name} | {sum(ok)}/{args.n} | {secs.mean():.1f} | {secs.max():.1f} | "
            f"{failed or '-'} |"
        )
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
