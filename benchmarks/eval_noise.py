"""How much of the swing between evaluations is evaluation noise? For every finished run of an
experiment, the final EMA weights are evaluated again on K more disjoint sets of episodes
(other odd env seeds) and the spread of those success rates is set beside the spread of the
run's own evaluation curve and the binomial standard error sqrt(p (1 - p) / n).

    python benchmarks/eval_noise.py cpu_tuning --sets 3 [--methods mp1,flowpolicy]

Writes a Markdown table to stdout and results/eval_noise_<experiment>.md."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from mp1bench.pretrained import evaluate_weights
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.runner import expand


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("experiment")
    ap.add_argument("--sets", type=int, default=3, help="extra episode sets per run")
    ap.add_argument("--methods", default="", help="comma-separated filter")
    ap.add_argument("--tasks", default="", help="comma-separated filter")
    ap.add_argument("--results", default=None)
    ap.add_argument("--data", default=None)
    args = ap.parse_args()
    split = lambda s: [x for x in s.split(",") if x]  # noqa: E731
    exp = expand(args.experiment, tasks=split(args.tasks) or None,
                 methods=split(args.methods) or None)  # fmt: skip
    lines = [
        f"# Evaluation noise against evaluation swing: {exp.name} [{exp.profile} profile]",
        "",
        f"`python benchmarks/eval_noise.py {args.experiment} --sets {args.sets}` "
        f"({time.strftime('%Y-%m-%d %H:%M')}). `final sets`: the final EMA weights on the "
        "run's own episodes, then on each extra disjoint set; `sd sets` their standard "
        "deviation; `binomial se` = sqrt(p(1-p)/n) at their mean p; `curve swing`: the mean "
        "absolute change between consecutive evaluations after epoch 0.",
        "",
        "| method | task | variant | curve | curve swing | final sets | sd sets | binomial se |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for job in exp.jobs:
        run = RunDir.of(job.spec.run_id, args.results)
        if not run.done:
            continue
        curve = [e.success_rate for e in RunRecords(run.path.name, run).evaluations()]
        n = job.spec.train["eval_episodes"]
        rates = [curve[-1]] + [
            evaluate_weights(job.spec.run_id, [], range(k * n, (k + 1) * n), args.results)[
                "success_rate"
            ]
            for k in range(1, args.sets + 1)
        ]
        p = float(np.mean(rates))
        swing = float(np.mean(np.abs(np.diff(curve[1:])))) if len(curve) > 2 else float("nan")
        lines.append(
            f"| {job.spec.method} | {job.spec.task} | {job.variant} | "
            f"{' '.join(f'{c:.1f}' for c in curve)} | {swing:.2f} | "
            f"{' '.join(f'{r:.1f}' for r in rates)} | {np.std(rates, ddof=1):.2f} | "
            f"{math.sqrt(p * (1 - p) / n):.2f} |"
        )
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    out = Path(f"results/eval_noise_{exp.name}.md")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
