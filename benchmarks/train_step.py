"""One optimiser step of each method at the cpu profile's size, this code against a baseline
commit (default: the one before the training fast paths), interleaved in one run.

Two worker processes (benchmarks/_train_step_worker.py), one per version, one thread each,
same weights, seeds and batch (32 windows of the cpu profile's door-open demos, generated if
missing: real clouds, as a step's cost depends on them), take turns: for each round and
method the baseline times `--steps` steps, then this code (the order alternates between
rounds), so drift in the host's speed hits both alike. Prints and writes (default
results/train_step_cpu.md) the min and median seconds per step of each, and the median of the
paired ratios new / old, with the load average before and after; `--bf16` adds this code at
precision=bf16 (a different setting: other numbers). `--runs` adds the training CPU-seconds
(`train_cpu_s`) of a short cpu-profile run of MP1 and DP3 on door-open (3 epochs, about 190
steps), baseline against this code.

    python benchmarks/train_step.py            # make bench-train
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from mp1bench.data.demos import generate_demos

ROOT = Path(__file__).resolve().parents[1]
WORKER = ROOT / "benchmarks" / "_train_step_worker.py"
BASELINE = "3439678"  # the last commit before the training fast paths
METHODS = ("mp1", "dp3", "simple_dp3", "flowpolicy")
RUN_ARGS = ["--profile", "cpu", "epochs=2", "eval_epochs=[2]", "eval_episodes=1", "eval_batch=1"]


def env_for(tree: Path) -> dict[str, str]:
    """The environment of a process that runs the code of `tree`, one thread."""
    return {
        **os.environ,
        "PYTHONPATH": str(tree),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "TQDM_DISABLE": "1",
    }


def export(revision: str, dest: Path) -> Path:
    """Write the package trees of `revision` into `dest` (git archive); return it."""
    dest.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "archive", revision, "mp1bench", "baselines", "tasks"],
        cwd=ROOT, capture_output=True, check=True,
    ).stdout  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


class Worker:
    """A worker process running one version's code, on the demo store `store`."""

    def __init__(self, tree: Path, store: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(WORKER), store],
            cwd=tree, env=env_for(tree), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        self.read()

    def read(self) -> dict:
        line = self.proc.stdout.readline()  # type: ignore[union-attr]
        if not line:
            sys.exit(f"train_step: a worker died (exit {self.proc.wait()})")
        return json.loads(line)

    def time(self, method: str, steps: int, precision: str = "fp32") -> dict:
        job = {"method": method, "steps": steps, "precision": precision}
        self.proc.stdin.write(json.dumps(job) + "\n")  # type: ignore[union-attr]
        self.proc.stdin.flush()  # type: ignore[union-attr]
        return self.read()

    def close(self) -> None:
        self.proc.stdin.close()  # type: ignore[union-attr]
        self.proc.wait()


def interleave(old: Worker, new: Worker, args: argparse.Namespace) -> dict[str, dict]:
    """Return {row: {"old": [s/step], "new": [s/step]}} of `args.rounds` paired rounds."""
    rows = {m: (m, "fp32") for m in args.methods}
    if args.bf16:
        rows.update({f"{m} bf16": (m, "bf16") for m in args.methods})
    times: dict[str, dict[str, list[float]]] = {r: {"old": [], "new": []} for r in rows}
    for method in args.methods:  # warm-up: first calls allocate and pick kernels
        old.time(method, 2)
        new.time(method, 2)
    for i in range(args.rounds):
        for row, (method, precision) in rows.items():
            order = [("old", old, "fp32"), ("new", new, precision)]
            for side, worker, prec in order if i % 2 == 0 else order[::-1]:
                times[row][side].append(worker.time(method, args.steps, prec)["s"] / args.steps)
    return times


def short_run(tree: Path, method: str, results: Path, data: str) -> float:
    """Return train_cpu_s of a short cpu-profile run of `method` on door-open in `tree`."""
    subprocess.run(
        [sys.executable, "-m", "mp1bench", "train", method, "door-open", *RUN_ARGS,
         "--results", str(results), "--data", data],
        cwd=tree, env=env_for(tree), check=True, capture_output=True,
    )  # fmt: skip
    summaries = list(results.glob("records/*/summary.json"))
    return float(json.loads(summaries[0].read_text())["train_cpu_s"])


def report(times: dict[str, dict], runs: dict, args: argparse.Namespace, load: tuple) -> str:
    lines = [
        "# One training step at the cpu profile's size: this code against the baseline",
        "",
        f"`python benchmarks/train_step.py` (`make bench-train`): baseline `{args.baseline}`, "
        f"U-Net (64, 128, 256), batch 32 of door-open's demo windows, 128 points, one thread "
        f"per process, {args.rounds} "
        f"interleaved rounds of {args.steps} steps (optimiser step, schedule, EMA). Load "
        f"average {load[0]:.2f} before, {load[1]:.2f} after ({os.cpu_count()} cores).",
        "",
        "| method | baseline min / median (ms) | this code min / median (ms) "
        "| median paired ratio |",
        "|---|---|---|---|",
    ]
    for row, t in times.items():
        old, new = np.array(t["old"]) * 1e3, np.array(t["new"]) * 1e3
        ratio = np.median(new / old)
        lines.append(
            f"| {row} | {old.min():.1f} / {np.median(old):.1f} | {new.min():.1f} / "
            f"{np.median(new):.1f} | {ratio:.3f} |"
        )
    if args.bf16:
        lines += ["", "`bf16` rows: this code at precision=bf16 against the baseline at fp32 "
                  "(autocast; other numbers than fp32, so part of the run id)."]  # fmt: skip
    if runs:
        lines += [
            "",
            "Training CPU-seconds (`train_cpu_s`) of `mp1bench train METHOD door-open "
            + " ".join(RUN_ARGS) + "` (3 epochs, one thread):",
            "",
            "| method | baseline (s) | this code (s) | ratio |",
            "|---|---|---|---|",
        ]  # fmt: skip
        lines += [f"| {m} | {o:.1f} | {n:.1f} | {n / o:.3f} |" for m, (o, n) in runs.items()]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=BASELINE, help="git revision to compare against")
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--bf16", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--runs", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--data", default=os.environ.get("MP1BENCH_DATA", str(ROOT / "data")))
    ap.add_argument("--out", default=str(ROOT / "results" / "train_step_cpu.md"))
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = export(args.baseline, Path(tmp) / "baseline")
        store = str(generate_demos("door-open", 10, 128, 0, args.data, progress=False))
        old, new = Worker(base, store), Worker(ROOT, store)
        try:
            times = interleave(old, new, args)
        finally:
            old.close()
            new.close()
        runs = {}
        if args.runs:
            data = str(Path(args.data).resolve())
            for m in ("mp1", "dp3"):
                runs[m] = tuple(
                    short_run(tree, m, Path(tmp) / f"{side}-{m}", data)
                    for side, tree in (("old", base), ("new", ROOT))
                )
    text = report(times, runs, args, (load0, os.getloadavg()[0]))
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
