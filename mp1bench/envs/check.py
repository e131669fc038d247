"""`mp1bench tasks check`: per task, the expert's success, the cost of a demo episode, and how
many points of the policy's cloud fall on the objects the task is about.

Visibility is measured with MuJoCo's segmentation rendering through the task's own camera and
crop: each point of the cloud (the same cloud the policy sees, for 128 and 512 points) is
labelled robot, one of the task's objects (`TaskInfo.objects`, each a body subtree) or the
rest, at the reset frame and at the middle of the expert's way to success.

The threshold, fixed before measuring: every object needs at least `MIN_OBJECT_POINTS` = 4
points in the 128-point cloud (the cpu profile's size) in every checked frame. Four points
that are not coplanar are the fewest that span a volume: with fewer, the cloud says where an
object is at best as a point or a line, not how it is placed or which way it faces, and farthest
point sampling moves single points between frames, so one or two points flicker in and out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from mp1bench import registry
from mp1bench.data.demos import demo_seed, record_episode

MIN_OBJECT_POINTS = 4
SIZES = (128, 512)
FRAMES = ("reset", "mid")


@dataclass
class TaskCheck:
    """What `check_task` measured for one task."""

    task: str
    suite: str
    in_table1: bool
    objects: tuple[str, ...]
    episodes: int
    successes: int
    demo_s: float  # mean seconds per expert episode, rendering every step as demo generation
    # (frame, size) -> minimum over checked episodes of the fewest points on any one object
    min_points: dict[tuple[str, int], int] = field(default_factory=dict)
    # (frame, size) -> mean over checked episodes of the share of points on all objects
    share: dict[tuple[str, int], float] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        """Return the expert's success rate."""
        return self.successes / self.episodes if self.episodes else float("nan")

    @property
    def flags(self) -> list[str]:
        """Return why the task is flagged (empty when it passes)."""
        out = []
        if not self.objects:
            out.append("no object to see (the goal is drawn in no image)")
        elif not self.min_points:  # vis_episodes=0: no frame was measured
            out.append("visibility not measured")
        elif min(self.min_points.get((f, SIZES[0]), 0) for f in FRAMES) < MIN_OBJECT_POINTS:
            out.append(f"an object has < {MIN_OBJECT_POINTS} of {SIZES[0]} points")
        return out


def _mid_state_recorder(env: Any) -> tuple[Callable[..., None], list[Any], list[int]]:
    """Return (on_step callback, saved kinematic states, first success step holder)."""
    data = env._sim_data()
    states: list[Any] = []
    first: list[int] = []

    def on_step(step: int, info: dict[str, Any]) -> None:
        states.append((data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy()))
        if info.get("success") and not first:
            first.append(step)

    return on_step, states, first


def _visibility(env: Any, n_objects: int) -> dict[int, tuple[int, float]]:
    """Return {size: (fewest points on one object, share of points on all objects)} now."""
    out = {}
    for size, (_, labels) in env.labelled_clouds(SIZES).items():
        counts = [int(np.sum(labels == 2 + i)) for i in range(n_objects)]
        out[size] = (min(counts) if counts else 0, float(np.mean(labels >= 2)))
    return out


def _restore(env: Any, state: Any) -> None:
    import mujoco

    data = env._sim_data()
    data.qpos[:], data.mocap_pos[:], data.mocap_quat[:] = state
    mujoco.mj_forward(env._camera.model, data)


def check_task(task: str, episodes: int, vis_episodes: int = 3, progress: bool = True) -> TaskCheck:
    """Run `episodes` expert episodes of `task` on the demo seeds (base seed 0) and measure
    object visibility on the first `vis_episodes` of them (see the module docstring)."""
    suite, info = registry.find_task(task)
    env = suite.make_env(info.name, 0, max(SIZES))
    expert = suite.expert(info.name)
    result = TaskCheck(info.name, suite.name, info.in_table1, tuple(info.objects), episodes, 0, 0.0)
    seen: dict[tuple[str, int], list[tuple[int, float]]] = {}
    spent = 0.0
    try:
        for e in tqdm(range(episodes), desc=f"check {info.name}", disable=not progress):
            on_step, states, first = _mid_state_recorder(env)
            start = time.perf_counter()
            arrays, succ, last = record_episode(
                env, expert, demo_seed(0, e), info.episode_length, on_step=on_step
            )
            spent += time.perf_counter() - start
            result.successes += int(last if info.success_rule == "final" else succ > 0)
            if e >= vis_episodes:
                continue
            mid = (first[0] if first else len(states)) // 2
            env.reset(seed=demo_seed(0, e))
            for frame, state in (("reset", None), ("mid", states[max(0, mid - 1)])):
                if state is not None:
                    _restore(env, state)
                for size, value in _visibility(env, len(info.objects)).items():
                    seen.setdefault((frame, size), []).append(value)
    finally:
        env.close()
    result.demo_s = spent / max(1, episodes)
    for key, values in seen.items():
        result.min_points[key] = min(v[0] for v in values)
        result.share[key] = float(np.mean([v[1] for v in values]))
    return result


def check_tasks(
    tasks: Sequence[str],
    episodes: int,
    vis_episodes: int = 3,
    progress: bool = True,
    reference: str | None = None,
) -> tuple[list[TaskCheck], float]:
    """Return (checks of `tasks`, the demo seconds per episode of `reference` (default: the
    first task), measured in this run: it is checked too if not among `tasks`)."""
    checks = [check_task(t, episodes, vis_episodes, progress) for t in tasks]
    reference = reference or checks[0].task
    ref = next((c for c in checks if c.task == reference), None)
    if ref is None:
        ref = check_task(reference, min(episodes, 5), 0, progress)
    return checks, ref.demo_s


def to_json(checks: list[TaskCheck], ref_s: float, episodes: int, reference: str) -> dict[str, Any]:
    """Return the checks as JSON-able data (the table's numbers, per task)."""
    return {
        "episodes": episodes,
        "reference_task": reference,
        "reference_demo_s": ref_s,
        "min_object_points": MIN_OBJECT_POINTS,
        "tasks": [
            {
                "task": c.task,
                "suite": c.suite,
                "in_table1": c.in_table1,
                "objects": list(c.objects),
                "episodes": c.episodes,
                "successes": c.successes,
                "demo_ratio": c.demo_s / ref_s,
                "min_points": {f"{f}_{n}": v for (f, n), v in c.min_points.items()},
                "share": {f"{f}_{n}": v for (f, n), v in c.share.items()},
                "flags": c.flags,
            }
            for c in checks
        ],
    }


def format_checks(checks: list[TaskCheck], ref_s: float, reference: str) -> str:
    """Return the Markdown table of `checks` (demo cost as a ratio to the reference task)."""
    head = (
        f"| suite | task | Table 1 | expert success | demo s / ep (x {reference}) | objects | "
        "min points 128 reset / mid | min points 512 reset / mid | "
        "object share 128 reset / mid | flag |"
    )
    lines = [head, "|" + "---|" * 10]
    for c in checks:
        mp = c.min_points
        lines.append(
            f"| {c.suite} | {c.task} | {'yes' if c.in_table1 else 'no'} | "
            f"{c.successes}/{c.episodes} | {c.demo_s / ref_s:.2f} | "
            f"{', '.join(c.objects) or '-'} | "
            f"{mp.get(('reset', 128), '-')} / {mp.get(('mid', 128), '-')} | "
            f"{mp.get(('reset', 512), '-')} / {mp.get(('mid', 512), '-')} | "
            f"{c.share.get(('reset', 128), 0):.0%} / {c.share.get(('mid', 128), 0):.0%} | "
            f"{'; '.join(c.flags) or 'ok'} |"
        )
    return "\n".join(lines) + "\n"
