"""`make gpu-check`: what a GPU changes, checked on one GPU in under 10 minutes and written to
one Markdown file: the CUDA and device-proofing tests, a paper-size latency table (also saved
where the sweep's cost model reads it), paper-profile training steps of each method (steps per
second, peak memory, tf32 and bf16 losses against fp32's) and an EGL render. Without CUDA it
runs what it can (the tests, a CPU training smoke, the render) and says what it skipped."""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import torch

from mp1bench.config import TrainConfig, apply_overrides
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy, measure_latency, random_batch
from mp1bench.loggers import NullLogger
from mp1bench.nn.ema import EMA
from mp1bench.profiles import load_profile
from mp1bench.train import steps

METHODS = ["mp1", "dp3", "simple_dp3", "flowpolicy"]
TESTS = [
    "tests/unit/test_latency.py",
    "tests/unit/test_rng.py",
    "tests/unit/nn/test_ema.py",
    "tests/unit/train/test_device_ready.py",
    "tests/unit/envs/test_egl_device.py",
    "tests/unit/evaluate/test_evaluator.py",
    "tests/unit/runner/test_gpu_path.py",
    "tests/unit/runner/test_gpus.py",
]
XML = """<mujoco><worldbody><camera name="cam" pos="0 0 2" xyaxes="1 0 0 0 1 0"/>
<geom type="plane" size="1 1 1"/><geom type="box" size="0.2 0.2 0.2" pos="0 0 0.3"/>
</worldbody></mujoco>"""


def run_tests() -> list[str]:
    """Return the Markdown lines of the tests' outcome (CUDA-only ones skip without CUDA)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", *TESTS]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    tail = [line for line in out.stdout.splitlines() if line.strip()][-8:]
    return [f"exit status {out.returncode}", "", "```", *tail, "```"]


def latency_table(device: torch.device, results: Path) -> list[str]:
    """Return the paper-size latency rows as Markdown (and save them for the cost model)."""
    from mp1bench.files import write_json
    from mp1bench.report.tables import latency_markdown

    rows = measure_latency(METHODS, "paper", device, reps=20, train=True)
    write_json(results / "latency" / f"{device.type}_paper.json", rows)
    return [latency_markdown(rows)]


def train_steps(method: str, size: str, device: torch.device, precision: str, n: int) -> dict:
    """Return {"steps_s", "peak_gb", "losses"} of `n` training steps of `method` at `size`'s
    nets and train settings on random data (the same data and initial weights every call)."""
    prof = load_profile(size)
    cfg = apply_overrides(TrainConfig(), {**prof.train, "warmup_steps": 10}, what="train")
    shapes = Shapes(num_points=cfg.num_points, agent_pos_dim=9, action_dim=4)
    policy = build_policy(method, shapes, size, device).train()
    opt = steps.make_optimizer(policy, cfg)
    loop = steps.Loop(
        policy,
        opt,
        steps.make_schedule(opt, cfg, n),
        EMA(policy),
        NullLogger(),
        precision=precision,
    )
    data = [random_batch(shapes, cfg.batch_size, device, actions=True, seed=i) for i in range(8)]
    losses, clock = [], _Clock(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    steps.train_epoch(loop, data[:2], device, 0)  # warm-up (cuDNN autotuning, allocator)
    clock.start()
    for chunk in range(0, n, len(data)):
        losses.append(steps.train_epoch(loop, data[: min(len(data), n - chunk)], device, chunk))
    elapsed = clock.stop()
    peak = torch.cuda.max_memory_allocated(device) / 2**30 if device.type == "cuda" else 0.0
    return {"steps_s": n / elapsed, "peak_gb": peak, "losses": losses}


class _Clock:
    """Wall time of a block of device work (synchronised on CUDA)."""

    def __init__(self, device: torch.device) -> None:
        self.device, self.t0 = device, 0.0

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def start(self) -> None:
        self._sync()
        self.t0 = time.perf_counter()

    def stop(self) -> float:
        self._sync()
        return time.perf_counter() - self.t0


def training_table(device: torch.device, size: str, n: int, precisions: list[str]) -> list[str]:
    """Return the Markdown table of `n` steps per method and precision."""
    lines = [
        "| method | precision | steps/s | peak GB | last loss | vs fp32 |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for method in METHODS:
        base = None
        for precision in precisions:
            r = train_steps(method, size, device, precision, n)
            last = r["losses"][-1]
            base = last if base is None else base
            ratio = f"{last / base:.3f}" if base else "-"
            lines.append(
                f"| {method} | {precision} | {r['steps_s']:.2f} | {r['peak_gb']:.1f} | "
                f"{last:.4f} | {ratio} |"
            )
    return lines


def egl_render(frames: int = 100) -> list[str]:
    """Return the Markdown lines of a depth render: backend, EGL device, renderer, ms/frame."""
    from mp1bench.envs.render import DepthCamera, gl_renderer, import_mujoco

    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = DepthCamera(model, "cam")
    cam.render(data)
    start = time.perf_counter()
    for _ in range(frames):
        cam.render(data)
    ms = (time.perf_counter() - start) / frames * 1e3
    renderer = gl_renderer(cam._renderer)
    cam.close()
    return [
        f"- MUJOCO_GL={os.environ.get('MUJOCO_GL')}, "
        f"MUJOCO_EGL_DEVICE_ID={os.environ.get('MUJOCO_EGL_DEVICE_ID', '(unset)')}",
        f"- renderer: {renderer or '(unreadable)'}",
        f"- 128 x 128 depth: {ms:.2f} ms per frame over {frames} frames",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--out", default="results/reports/gpu_check.md", help="the Markdown file written"
    )
    ap.add_argument("--results", default="results", help="results root (latency/ goes there)")
    ap.add_argument("--steps", type=int, default=300, help="training steps per method")
    ap.add_argument("--skip-tests", action="store_true", help="leave the tests out")
    args = ap.parse_args()
    cuda = torch.cuda.is_available()
    device = torch.device("cuda" if cuda else "cpu")
    if not cuda:
        torch.set_num_threads(1)  # a smoke on a shared CPU: more threads only contend
    started = time.perf_counter()
    name = torch.cuda.get_device_name() if cuda else platform.processor() or "CPU"
    doc = [
        "# GPU check",
        "",
        f"{name}; torch {torch.__version__}; host {platform.node()}.",
        "",
    ]
    skipped: list[str] = []
    sections: list[tuple[str, Any]] = [
        ("Tests", None if args.skip_tests else run_tests),
        (
            "Latency at paper size",
            (lambda: latency_table(device, Path(args.results))) if cuda else None,
        ),
        (
            f"Training, paper profile, {args.steps} steps per method",
            (lambda: training_table(device, "paper", args.steps, ["fp32", "tf32", "bf16"]))
            if cuda
            else None,
        ),
        (
            "Training smoke on the CPU (cpu profile, 2 steps, fp32, one thread)",
            None if cuda else (lambda: training_table(device, "cpu", 2, ["fp32"])),
        ),
        ("EGL render", egl_render),
    ]
    for title, make in sections:
        if make is None:
            if title == "Tests":
                skipped.append("Tests (--skip-tests)")
            elif not cuda:
                skipped.append(f"{title} (no CUDA device)")
            continue
        t0 = time.perf_counter()
        try:
            body = make()
        except Exception as exc:  # one failing part must not hide the others
            body = [f"FAILED: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"]
        doc += [f"## {title}", "", *body, "", f"({time.perf_counter() - t0:.0f} s)", ""]
    if skipped:
        doc += ["## Skipped", "", *[f"- {s}" for s in skipped], ""]
    doc.append(f"Total {time.perf_counter() - started:.0f} s.")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(doc) + "\n")
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
