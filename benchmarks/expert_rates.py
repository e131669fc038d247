"""Success rates of Meta-World experts, metaworld's own beside the catalogue's, on seed ranges.

The episodes run through the suite's env with no point cloud rendered after reset (the
experts read the raw state), so 100 episodes take seconds; success at any step of the task's
episode length, as the demos count it. A range the catalogue's expert was not tuned on (e.g.
1000:1100) is the fair comparison.

    python benchmarks/expert_rates.py --tasks stick-pull disassemble --seeds 0:40:2 1000:1100
"""

from __future__ import annotations

import argparse
import statistics
import warnings

from tasks.metaworld import SUITE, MetaWorldExpert


def seed_range(text: str) -> range:
    """Return the range of "start:stop[:step]"."""
    return range(*(int(x) for x in text.split(":")))


def rate(task: str, expert_name: str | None, seeds: range) -> tuple[int, float | None]:
    """Return (successes, median success step) of the expert over episodes from `seeds`."""
    info = SUITE.task_info(task)
    env = SUITE.make_env(task, seed=0, num_points=64)
    expert = MetaWorldExpert(task, expert_name)
    steps = []
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            for step in range(1, info.episode_length + 1):
                _, _, _, truncated, step_info = env.step(expert(env, obs), observe=False)
                if step_info["success"]:
                    steps.append(step)
                    break
                if truncated:
                    break
    finally:
        env.close()
    return len(steps), (statistics.median(steps) if steps else None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["stick-pull", "disassemble"])
    parser.add_argument("--seeds", nargs="+", default=["0:40:2", "1000:1100", "1100:1200"])
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=UserWarning)
    print("| task | expert | seeds | success | median success step |")
    print("|---|---|---|---|---|")
    for task in args.tasks:
        own = SUITE.task_info(task).extra.get("expert")
        for name in dict.fromkeys([None, own]):
            for text in args.seeds:
                seeds = seed_range(text)
                wins, median = rate(task, name, seeds)
                label = name or "metaworld's"
                print(f"| {task} | {label} | {text} | {wins}/{len(seeds)} | {median} |", flush=True)


if __name__ == "__main__":
    main()
