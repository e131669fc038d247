"""Time predict_action of the four methods side by side on CPU at the cpu and paper sizes and
write a Markdown table (stdout and results/latency_cpu.md), with DP3/MP1 and FlowPolicy/MP1.

Paper size on CPU is slow (the 255M U-Net's forward is ~80 ms at batch 1), so it gets fewer
repetitions. Targets: DP3/MP1 >= 9 at paper size; FlowPolicy/MP1 within 10% of 1."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from mp1bench.latency import measure_latency
from mp1bench.report.tables import latency_markdown, latency_ratios

METHODS = ["mp1", "flowpolicy", "dp3", "simple_dp3"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--methods", nargs="+", default=METHODS)
    ap.add_argument("--sizes", nargs="+", default=["cpu", "paper"])
    ap.add_argument("--reps-cpu", type=int, default=50)
    ap.add_argument("--reps-paper", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--points", type=int, default=512)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fast", action="store_true", help="enable the fast inference path")
    ap.add_argument("--out", default="results/latency_cpu.md")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    parts = [
        "# predict_action latency on CPU",
        "",
        f"`python benchmarks/latency.py` ({time.strftime('%Y-%m-%d %H:%M')}, torch "
        f"{torch.__version__}, {args.points} points, batch 1). Median and IQR over repetitions, "
        "methods alternated within each repetition; untrained weights.",
    ]
    for size in args.sizes:
        reps = args.reps_paper if size == "paper" else args.reps_cpu
        start = time.perf_counter()
        rows = measure_latency(
            args.methods,
            size=size,
            device="cpu",
            batch=1,
            warmup=args.warmup,
            reps=reps,
            fast=args.fast,
            num_points=args.points,
        )
        rel = latency_ratios(rows)
        parts += ["", f"## size {size}", "", latency_markdown(rows), ""]
        if "dp3" in rel:
            parts.append(f"- DP3 / MP1: {rel['dp3']:.2f}")
        if "flowpolicy" in rel:
            parts.append(f"- FlowPolicy / MP1: {rel['flowpolicy']:.2f}")
        parts.append(f"- measured in {time.perf_counter() - start:.0f} s")
    text = "\n".join(parts) + "\n"
    print(text, end="")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
