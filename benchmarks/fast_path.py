"""Does the fast inference path pay on CPU? Plain vs fast (noise buffer, inference mode) vs
fast + torch.compile, side by side per method (one thread, batch 1, 512 points), with the
largest action difference from the plain path. Channels-last is not measured: it is a layout
for 4-d (image) tensors and the policies' convolutions are 1-d.

Writes a Markdown table to stdout and results/fast_path_cpu.md."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from mp1bench.latency import compare_inference_paths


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
