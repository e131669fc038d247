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

`--disagreement K` measures instead how much the MPPI expert disagrees with itself: at every
10th step of K episodes, two planner calls from the same state with other noise, |a1 - a2|
over the spread of the episode's actions (per joint, then the mean): the noise in the target
a policy is fit to, on the scale of `step change / sd`. `--latch K` counts the points on
adroit-door's latch at 128 and 512 points at steps 1, 20, 40 and 60 of K expert episodes;
`--pen-rules K` scores K pen expert episodes by our success rule and by DP3's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np


def roll(
    task: str, episode: int, seed: int = 0, planner: dict[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Return (actions (T, Da), per-step success (T,)) of the expert's episode `episode`;
    `planner` overrides an Adroit planner's parameters (e.g. {"smoothing": 0.7})."""
    from mp1bench.data.demos import demo_seed, record_episode
    from mp1bench.registry import find_task

    suite, info = find_task(task)
    env_seed = demo_seed(seed, episode)
    env = suite.make_env(info.name, env_seed, 128)
    steps: list[bool] = []
    try:
        frames, _, _ = record_episode(
            env, suite.expert(info.name, **(planner or {})), env_seed, info.episode_length,
            on_step=lambda _step, step_info: steps.append(bool(step_info.get("success"))),
        )  # fmt: skip
    finally:
        env.close()
    return frames["action"], np.asarray(steps, dtype=bool)


def disagreement(task: str, episode: int, every: int = 10, seed: int = 0) -> float:
    """Return how far two planner calls from the same state, with other noise, land apart:
    the mean over joints of |a1 - a2| / sd (sd: the spread of the episode's own actions), at
    every `every`-th step of the expert's episode `episode`. The episode itself goes on with
    the planner's own calls, so it is the demo generation would record."""
    from mp1bench.data.demos import demo_seed
    from mp1bench.registry import find_task

    suite, info = find_task(task)
    env_seed = demo_seed(seed, episode)
    env = suite.make_env(info.name, env_seed, 128)
    planner = suite.expert(info.name)
    pairs, actions = [], []
    try:
        obs, _ = env.reset(seed=env_seed)
        for step in range(info.episode_length):
            if step % every == 0 and step:
                pairs.append(_two_calls(planner, env, obs, step))
            action = planner(env, obs)
            actions.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    finally:
        env.close()
    sd = np.asarray(actions).std(axis=0)
    moving = sd > 1e-6
    gaps = [np.abs(a1 - a2)[moving] / sd[moving] for a1, a2 in pairs]
    return float(np.mean(gaps))


LATCH_STEPS = (1, 20, 40, 60)  # the door's first success comes at a median step 54


def latch_points(episode: int, seed: int = 0) -> dict[int, list[int]]:
    """Return {points: [points on the door's latch at each of LATCH_STEPS]} of the door
    expert's episode `episode`, at 128 and 512 points (MuJoCo's segmentation through the
    observation's own camera, crop and sampling: `labelled_clouds`)."""
    import dataclasses

    from mp1bench.data.demos import demo_seed
    from mp1bench.registry import find_task

    suite, info = find_task("adroit-door")
    env_seed = demo_seed(seed, episode)
    env = suite.make_env(info.name, env_seed, 512)
    env.task_info = dataclasses.replace(env.task_info, objects=("door", "latch"))  # latch: 3
    planner, out = suite.expert(info.name), {128: [], 512: []}
    try:
        obs, _ = env.reset(seed=env_seed)
        for step in range(1, max(LATCH_STEPS) + 1):
            obs, *_ = env.step(planner(env, obs))
            if step in LATCH_STEPS:
                for n, (_, labels) in env.labelled_clouds((128, 512)).items():
                    out[n].append(int((labels == 3).sum()))
    finally:
        env.close()
    return out


def pen_rules(episode: int, seed: int = 0) -> dict[str, bool]:
    """Return the pen expert's episode `episode` scored by each rule: ours (distance < 0.075
    and orientation similarity > 0.95 at the last of 200 steps), DP3's (orientation > 0.95
    only, at raw step 100, its 50 decisions at action repeat 2), and orientation only at the
    last step, from the env's own per-step distance and orientation."""
    from mp1bench.data.demos import demo_seed
    from mp1bench.registry import find_task

    suite, info = find_task("adroit-pen")
    env_seed = demo_seed(seed, episode)
    env = suite.make_env(info.name, env_seed, 128)
    planner, raw, steps = suite.expert(info.name), None, []
    try:
        obs, _ = env.reset(seed=env_seed)
        raw = env.raw
        for _ in range(info.episode_length):
            obs, *_ = env.step(planner(env, obs))
            steps.append(_pen_state(raw))
    finally:
        env.close()
    dist, orien = np.array(steps).T
    return {
        "ours (both, step 200)": bool(dist[-1] < 0.075 and orien[-1] > 0.95),
        "DP3 (orientation, step 100)": bool(orien[99] > 0.95),
        "orientation, step 200": bool(orien[-1] > 0.95),
        "both, step 100": bool(dist[99] < 0.075 and orien[99] > 0.95),
    }


def _pen_state(raw: Any) -> tuple[float, float]:
    """Return (goal distance, orientation similarity) as the pen env computes them."""
    d = raw.data
    pos, goal = d.xpos[raw.obj_body_id], d.site_xpos[raw.eps_ball_site_id]
    orien = (d.site_xpos[raw.obj_t_site_id] - d.site_xpos[raw.obj_b_site_id]) / raw.pen_length
    want = (d.site_xpos[raw.tar_t_site_id] - d.site_xpos[raw.tar_b_site_id]) / raw.tar_length
    return float(np.linalg.norm(pos - goal)), float(np.dot(orien, want))


def _two_calls(planner: Any, env: Any, obs: Any, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Return two of the planner's actions from the env's current state, each from its own
    noise; the planner's warm start and generator are put back after."""
    plan, rng = planner._plan.copy(), planner._rng
    out = []
    for k in (1, 2):
        planner._plan, planner._rng = plan.copy(), np.random.default_rng([step, k])
        out.append(planner(env, obs))
    planner._plan, planner._rng = plan, rng
    return out[0], out[1]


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
    parser.add_argument(
        "--disagreement", type=int, default=0, metavar="K",
        help="instead: two planner calls from one state, on K episodes per task",
    )  # fmt: skip
    parser.add_argument(
        "--latch", type=int, default=0, metavar="K",
        help="instead: points on adroit-door's latch at 128 and 512 points, K episodes",
    )  # fmt: skip
    parser.add_argument(
        "--pen-rules", type=int, default=0, metavar="K",
        help="instead: K pen expert episodes scored by our rule and by DP3's",
    )  # fmt: skip
    parser.add_argument(
        "--planner", nargs="*", default=[], metavar="KEY=VALUE",
        help="override Adroit planner parameters, e.g. smoothing=0.7 samples=48",
    )  # fmt: skip
    args = parser.parse_args()
    planner = {k: float(v) for k, v in (item.split("=", 1) for item in args.planner)}
    if args.pen_rules:
        scored = [pen_rules(e) for e in range(args.pen_rules)]
        for rule in scored[0]:
            print(f"| {rule} | {sum(s[rule] for s in scored)}/{len(scored)} |", flush=True)
        return
    if args.latch:
        for e in range(args.latch):
            counts = latch_points(e)
            print(f"| {e} | " + " | ".join(f"{counts[n]}" for n in (128, 512)) + " |")
        return
    if args.disagreement:
        for task in args.tasks:
            gaps = [disagreement(task, e) for e in range(args.disagreement)]
            print(f"| {task} | {args.disagreement} | {np.mean(gaps):.2f} |", flush=True)
        return
    rows = []
    for task in args.tasks:
        start = time.perf_counter()
        episodes = [roll(task, e, planner=planner) for e in range(args.n)]
        rows.append(summarise(task, episodes, time.perf_counter() - start))
        print(table(rows[-1:]), flush=True)
    text = (
        f"# Expert demos: roughness and held success\n\n{table(rows)}\n\n"
        f"`python benchmarks/adroit_demos.py --tasks {' '.join(args.tasks)} --n {args.n}"
        + "".join(f" --planner {item}" for item in args.planner)
        + "`, "
        f"{time.strftime('%Y-%m-%d')}: the experts' first {args.n} demo seeds per task "
        "(the seeds demo generation tries first: rejected attempts included).\n"
    )
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
