"""Does the fast inference path pay on CPU? Plain vs fast (noise buffer, inference mode) vs
fast + torch.compile, side by side per method (one thread, batch 1, 512 points), with the
largest action difference from the plain path. Channels-last is not measured: it is a layout
for 4-d (image) tensors and the policies' convolutions are 1-d.

Writes a Markdown table to stdout and results/fast_path_cpu.md."""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mp1bench.interface import Shapes
from mp1bench.latency import alternate, build_policy, random_batch

PATH_MODES = ("plain", "fast", "fast+compile")


def compare_inference_paths(
    method: str,
    size: str = "cpu",
    device: str | torch.device = "cpu",
    modes: Iterable[str] = PATH_MODES,
    warmup: int = 5,
    reps: int = 50,
    num_points: int = 512,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Return one row per inference path of `method` (plain, fast, fast+compile, and on CUDA
    fast+graph), timed side by side on identical copies of one policy, alternated per rep.

    Rows: method, size, mode, median_ms, iqr_ms, x_plain (median / plain median) and
    max_abs_diff (largest difference of the path's actions from the plain path's for the
    same noise).
    """
    device = torch.device(device)
    shapes = Shapes(num_points=num_points, agent_pos_dim=9, action_dim=4)
    obs = random_batch(shapes, 1, device, seed=seed)
    flags = {
        "plain": None,
        "fast": {},
        "fast+compile": {"compile": True},
        "fast+graph": {"cuda_graph": True},
    }
    policies: dict[str, Any] = {}
    for mode in modes:
        policy = build_policy(method, shapes, size, device, None, seed)
        if flags[mode] is not None:
            policy.enable_fast_inference(1, device, obs_example=obs, **flags[mode])
        policies[mode] = policy
    noise = policies["plain"].draw_noise(1, torch.Generator().manual_seed(seed))
    ref = policies["plain"].predict_action(obs, noise=noise)
    diffs = {
        m: float((p.predict_action(obs, noise=noise) - ref).abs().max())
        for m, p in policies.items()
    }
    fns = {m: (lambda p=p: p.predict_action(obs)) for m, p in policies.items()}
    times = alternate(fns, device, warmup, reps)
    plain = float(np.median(times["plain"]))
    rows = []
    for mode, t in times.items():
        q1, med, q3 = np.percentile(t, [25, 50, 75])
        rows.append(
            {
                "method": method,
                "size": size,
                "mode": mode,
                "median_ms": float(med),
                "iqr_ms": float(q3 - q1),
                "x_plain": float(med) / plain,
                "max_abs_diff": diffs[mode],
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--methods", nargs="+", default=["mp1", "flowpolicy", "dp3", "simple_dp3"])
    ap.add_argument("--size", default="cpu")
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="results/fast_path_cpu.md")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    lines = [
        "# Inference paths on CPU",
        "",
        f"`python benchmarks/fast_path.py --size {args.size}` ({time.strftime('%Y-%m-%d %H:%M')},"
        f" torch {torch.__version__}, {args.threads} thread(s), batch 1, 512 points,"
        f" {args.reps} alternated reps, untrained weights).",
        "",
        "| method | size | path | median ms | IQR ms | x plain | max abs diff |",
        "|---|---|---|---|---|---|---|",
    ]
    for method in args.methods:
        for r in compare_inference_paths(method, args.size, reps=args.reps):
            lines.append(
                f"| {r['method']} | {r['size']} | {r['mode']} | {r['median_ms']:.2f} | "
                f"{r['iqr_ms']:.2f} | {r['x_plain']:.2f} | {r['max_abs_diff']:.1e} |"
            )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
