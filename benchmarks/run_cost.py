"""What a cpu-profile run costs, at a starting commit and now, side by side on one machine.

The starting commit is checked out in a git worktree; both versions are measured by the same
probe (`benchmarks/_run_cost_probe.py`) in their own processes, one thread, one at a time,
alternating old, new, old, new (a shared host's speed drifts by tens of percent over minutes),
with the same weights (EMA weights of finished cpu-profile runs) and the same seeds:
- evaluation episodes per second on one task: the starting commit's evaluation; the current
  code sequential (no early stop, every frame rendered), with early stop and skipped renders,
  and batched (all episodes in lockstep);
- training seconds per epoch (about 63 steps on door-open at the cpu profile) per method, and
  the epoch's mean loss (the two versions must agree);
- optionally (`--whole`) a whole `mp1bench train METHOD TASK --profile cpu` per method.
Medians of `--reps`. Writes a Markdown table (default results/run_cost_cpu.md).

    python benchmarks/run_cost.py --baseline 88d99bd --weights results
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "benchmarks" / "_run_cost_probe.py"
METHODS = ("mp1", "dp3", "simple_dp3", "flowpolicy")


def find_weights(results: Path, methods: list[str], task: str) -> dict[str, str]:
    """Return {method: final.pt} of finished cpu-profile runs of `task` under `results`."""
    found = {}
    for summary in sorted(results.glob("records/*/summary.json")):
        s = json.loads(summary.read_text())
        if s["method"] in methods and s["task"] == task and s["profile"] == "cpu":
            final = results / "runs" / summary.parent.name / "final.pt"
            found.setdefault(s["method"], str(final.resolve()))
    missing = [m for m in methods if m not in found]
    if missing:
        sys.exit(f"run_cost: no finished cpu-profile {task} run of {missing} under {results}")
    return found


def env_for(root: Path) -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": str(root),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "LP_NUM_THREADS": "1",  # llvmpipe renders on one thread in both (the protocol's one)
        "TQDM_DISABLE": "1",
    }


def probe(root: Path, args: dict) -> dict:
    out = subprocess.run(
        [sys.executable, str(PROBE), json.dumps(args)],
        env=env_for(root),
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode:
        sys.exit(f"run_cost: the probe failed in {root}:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def merge(runs: list[dict]) -> dict:
    """Return one probe result of several one-rep probe results (their timings pooled)."""
    out = runs[0]
    for other in runs[1:]:
        for method, modes in other["eval"].items():
            for mode, m in modes.items():
                out["eval"][method][mode]["seconds"] += m["seconds"]
        for method, t in other["train"].items():
            out["train"][method]["epoch_seconds"] += t["epoch_seconds"]
            out["train"][method]["epoch_loss"] += t["epoch_loss"]
    return out


def interleaved(base: Path, job: dict, base_data: Path, reps: int) -> tuple[dict, dict]:
    """Return (old, new) probe results of `reps` one-rep probes taken old, new, old, new, ...
    so that a machine whose speed drifts (shared hosts) biases neither version; the starting
    commit reads its demos from `base_data`."""
    one = {**job, "reps": 1}
    old, new = [], []
    for _ in range(reps):
        old.append(probe(base, {**one, "data": str(base_data)}))
        new.append(probe(ROOT, one))
    return merge(old), merge(new)


def same_demos(base_data: Path, data: Path, task: str) -> str:
    """Return "yes" if the starting commit trained on the same demo stores as the new code
    (equal digests of every store of `task` in both roots), else "no"."""
    code = (
        "import sys; from mp1bench.data.store import read_store\n"
        "print(*(read_store(p).digest() for p in sys.argv[1:]))"
    )
    digests = []
    for root in (base_data, data):
        stores = sorted(root.glob(f"*/{task}/*.zarr"))
        out = subprocess.run(
            [sys.executable, "-c", code, *map(str, stores)],
            env=env_for(ROOT), capture_output=True, text=True, check=True,
        )  # fmt: skip
        digests.append({p.name: d for p, d in zip(stores, out.stdout.split())})
    old, new = digests
    return "yes" if all(old.get(k) == v for k, v in new.items()) else "no"


def baseline_data(data: Path, task: str, scratch: Path) -> Path:
    """Return a demo root for the starting commit: a copy of `task`'s demo stores under
    `data`. A version whose suite or generator version differs finds them stale and
    regenerates its copy, never the user's stores (which the new code would then regenerate
    again, run after run)."""
    out = scratch / "data_baseline"
    for folder in data.glob(f"*/{task}"):
        shutil.copytree(folder, out / folder.parent.name / task)
    return out


def whole_run(root: Path, method: str, task: str, data: str) -> float:
    with tempfile.TemporaryDirectory() as results:
        start = time.perf_counter()
        cmd = [sys.executable, "-m", "mp1bench", "train", method, task, "--profile", "cpu"]
        cmd += ["--results", results, "--data", data]
        subprocess.run(cmd, env=env_for(root), cwd=root, check=True, capture_output=True)
        return time.perf_counter() - start


def train_lines(old: dict, new: dict, same_data: str) -> list[str]:
    """Return the training table's lines (seconds per epoch and the loss checks)."""
    lines = [
        "",
        "| method | old s / epoch | new s / epoch | new / old | steps / epoch | first-batch loss"
        " and gradient norm, relative difference | epoch losses, largest difference |",
        "|---|---|---|---|---|---|---|",
    ]
    for method, n in new["train"].items():
        o = old["train"][method]
        so, sn = np.median(o["epoch_seconds"]), np.median(n["epoch_seconds"])
        diff = max(abs(a - b) for a, b in zip(o["epoch_loss"], n["epoch_loss"]))
        rel_l = abs(o["first_loss"] - n["first_loss"]) / abs(o["first_loss"])
        rel_g = abs(o["first_grad_norm"] - n["first_grad_norm"]) / abs(o["first_grad_norm"])
        lines.append(
            f"| {method} | {so:.2f} | {sn:.2f} | {sn / so:.3f} | {n['steps_per_epoch']} | "
            f"{rel_l:.1e}, {rel_g:.1e} | {diff:.1e} |"
        )
    if "mp1" in new["train"] and "dp3" in new["train"]:
        ratio = np.median(new["train"]["mp1"]["epoch_seconds"]) / np.median(
            new["train"]["dp3"]["epoch_seconds"]
        )
        lines += ["", f"MP1's training step / DP3's (new): {ratio:.2f}."]
    lines += [
        "",
        "Epoch losses drift apart after the first step: the new code's fused AdamW rounds "
        "differently (equal to rounding, not bitwise); the first batch's loss and gradient at "
        "the same weights are the comparison that holds the objectives equal.",
        "",
        f"Both versions trained on the same demo stores: {same_data}"
        + (
            ""
            if same_data == "yes"
            else " (the starting commit's suite or demo generator is older:"
            " it regenerated its own copy, so the loss columns compare different data and only"
            " the times compare)"
        )
        + ".",
    ]
    return lines


def table(old: dict, new: dict, whole: dict, args: argparse.Namespace, same_data: str) -> str:
    lines = [
        f"# Run cost at the cpu profile: {args.baseline} (old) against the working tree (new)",
        "",
        f"One thread, one measurement at a time, old and new interleaved, median of {args.reps}; "
        f"task {args.task}, "
        f"{args.episodes} evaluation episodes on the same EMA weights and seeds.",
        "",
        "| method | evaluation | episodes / s | x old | same success as new sequential |",
        "|---|---|---|---|---|",
    ]
    for method, modes in new["eval"].items():
        olds = old["eval"][method]
        # a starting commit before per-episode noise has one mode ("old"); a later one has the
        # same modes as the new code, each compared with its own counterpart
        o = olds.get("old", olds.get("sequential"))
        base = args.episodes / np.median(o["seconds"])
        lines.append(f"| {method} | old | {base:.2f} | 1.00 | - |")
        ref = modes["sequential"]["success"]
        for mode, m in modes.items():
            rate = args.episodes / np.median(m["seconds"])
            same = "yes" if m["success"] == ref else "no"
            if mode in olds and "old" not in olds:
                same += ", and as old" if m["success"] == olds[mode]["success"] else ", not as old"
            lines.append(f"| {method} | {mode} | {rate:.2f} | {rate / base:.2f} | {same} |")
    if new["train"]:
        lines += train_lines(old, new, same_data)
    if whole:
        lines += ["", "| method | whole run old s | new s | new / old |", "|---|---|---|---|"]
        for method, (a, b) in whole.items():
            lines.append(f"| {method} | {a:.0f} | {b:.0f} | {b / a:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="the starting commit (any git revision)")
    ap.add_argument("--weights", default="results", help="results folder with finished runs")
    ap.add_argument("--eval-methods", nargs="+", default=["mp1", "dp3"])
    ap.add_argument("--train-methods", nargs="*", default=list(METHODS))
    ap.add_argument("--task", default="door-open")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument(
        "--whole",
        nargs="*",
        default=None,
        metavar="METHOD",
        help="also time whole cpu-profile runs (of these methods; none: all)",
    )
    ap.add_argument("--data", default=os.environ.get("MP1BENCH_DATA", "data"))
    ap.add_argument("--out", default=str(ROOT / "results" / "run_cost_cpu.md"))
    args = ap.parse_args()
    weights = find_weights(Path(args.weights), args.eval_methods, args.task)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(base), args.baseline],
            cwd=ROOT, check=True, capture_output=True,
        )  # fmt: skip
        try:
            job = {
                "weights": weights,
                "task": args.task,
                "data": str(Path(args.data).resolve()),
                "scratch": tmp,
                "episodes": args.episodes,
                "reps": args.reps,
                "train_methods": args.train_methods,
            }
            base_data = baseline_data(Path(job["data"]), args.task, Path(tmp))
            old, new = interleaved(base, job, base_data, args.reps)
            same_data = same_demos(base_data, Path(job["data"]), args.task)
            whole = {}
            if args.whole is not None:
                for m in args.whole or args.train_methods:
                    whole[m] = (
                        whole_run(base, m, args.task, str(base_data)),
                        whole_run(ROOT, m, args.task, job["data"]),
                    )
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT)
    text = table(old, new, whole, args, same_data)
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
