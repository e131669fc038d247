"""Per-frame cost of the Meta-World observation pipeline (the render with every geom, and with
the geoms beyond the crop box left out, as the env renders) and demo-generation time per episode.

Run: .venv/bin/python benchmarks/obs_pipeline.py [--frames 200] [--task door-open]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings

from mp1bench.data.demos import generate_demos
from mp1bench.envs.pointcloud import depth_to_points, farthest_point_sample
from tasks.metaworld import SUITE


def frame_costs(task: str, points: int, frames: int) -> dict[str, float]:
    """Return median ms per stage over `frames` frames of an expert rollout of `task`."""
    env = SUITE.make_env(task, seed=0, num_points=points)
    expert = SUITE.expert(task)
    cam, data = env._camera, env.unwrapped_mw.data
    lo, hi = env.crop_min, env.crop_max
    times: dict[str, list[float]] = {
        "full_render": [], "render": [], "backproject": [], "crop": [], "fps": []
    }  # fmt: skip
    obs, _ = env.reset()
    for i in range(frames + 10):  # 10 warm-up frames
        tf = time.perf_counter()
        cam.render(data)  # every geom drawn, as before the render left out the box's outside
        t0 = time.perf_counter()
        depth = cam.render(data, box=(lo, hi))
        t1 = time.perf_counter()
        pts = depth_to_points(depth, cam.fovy, *cam.pose(data))
        t2 = time.perf_counter()
        kept = pts[env._keep(pts)]
        t3 = time.perf_counter()
        farthest_point_sample(kept, points, seed=None)
        t4 = time.perf_counter()
        if i >= 10:
            for key, dt in zip(times, (t0 - tf, t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                times[key].append(dt * 1e3)
        obs, _, _, truncated, _ = env.step(expert(env, obs))
        if truncated:
            obs, _ = env.reset()
    env.close()
    out = {k: statistics.median(v) for k, v in times.items()}
    out["total"] = sum(v for k, v in out.items() if k != "full_render")
    out["cropped_points"] = float(len(kept))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--task", default="door-open")
    parser.add_argument("--demo-tasks", nargs="*", default=["reach", "door-open", "button-press"])
    parser.add_argument("--episodes", type=int, default=2)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=UserWarning)
    print(f"observation pipeline, {args.task}, 128x128 depth, median of {args.frames} frames (ms)")
    print(
        f"{'points':>6} {'full render':>11} {'render':>7} {'backproj':>8} {'crop':>6} {'fps':>6} "
        f"{'total':>7}"
    )
    for points in (512, 1024):
        c = frame_costs(args.task, points, args.frames)
        print(
            f"{points:>6} {c['full_render']:11.2f} {c['render']:7.2f} {c['backproject']:8.2f} "
            f"{c['crop']:6.2f} {c['fps']:6.2f} {c['total']:7.2f}   "
            f"(from {int(c['cropped_points'])} cropped points)"
        )
    print(f"demo generation, 512 points, {args.episodes} episodes of 200 steps (s per episode)")
    for task in args.demo_tasks:
        with tempfile.TemporaryDirectory() as root:
            t0 = time.perf_counter()
            generate_demos(task, args.episodes, 512, seed=0, root=root, progress=False)
            dt = time.perf_counter() - t0
        print(f"  {task:14s} {dt / args.episodes:6.2f}")


if __name__ == "__main__":
    main()
