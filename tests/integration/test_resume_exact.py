"""Exact resume: a smoke run SIGKILLed at random moments and resumed ends with the same weights,
evaluations and training log as an uninterrupted run, bit for bit on CPU; `train` refuses a
run whose lock a sweep holds; SIGTERM to a sweep checkpoints and starts no new run."""

import os
import random
import signal
import subprocess
import sys
import time

import pytest
import torch

from mp1bench.files import read_jsonl
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import run_lock

pytestmark = pytest.mark.slow

# a task outside Table 1: no experiment has inference-only variants of it, so a run is short
TASK = "button-press-topdown"
TIMING = ("wall_s", "eval_s", "infer_ms", "train_cpu_s")


def _cli(args, **kw):
    env = {**os.environ, "TQDM_DISABLE": "1"}
    cmd = [sys.executable, "-m", "mp1bench", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _train_args(results, data_root, method="mp1", task=TASK):
    # on the CPU even where a GPU is visible: GPU kernels are not bitwise deterministic
    return ["train", method, task, "--profile", "smoke", "--results", str(results),
            "--data", str(data_root), "--runtime", "device=cpu"]  # fmt: skip


def _untimed(records):
    return [{k: v for k, v in r.items() if not k.startswith(TIMING)} for r in records]


def _outcome(run):
    weights = torch.load(run.final, weights_only=True)["ema"]
    return weights, _untimed(read_jsonl(run.evals)), _untimed(read_jsonl(run.train_log))


def _progress(run):
    """Records written so far: lines of the run's evaluations and training log."""
    return sum(len(f.read_text().splitlines()) for f in (run.evals, run.train_log) if f.exists())


def test_killed_anywhere_and_resumed_equals_uninterrupted(tmp_path, data_root):
    spec, *_ = resolve("mp1", TASK, 0, "smoke")
    ref_root, kill_root = tmp_path / "ref", tmp_path / "killed"
    proc = _cli(_train_args(ref_root, data_root))
    assert proc.wait(timeout=300) == 0, proc.communicate()
    ref = RunDir.of(spec.run_id, ref_root)
    events = _progress(ref)  # a kill is timed by the records a run has written, not by a clock:
    stage_s = (ref.summary.stat().st_mtime - ref.spec.stat().st_mtime) / events  # machines differ
    killed = RunDir.of(spec.run_id, kill_root)
    rng = random.Random(0)
    kills = 0
    while not killed.done and kills < 6:
        proc = _cli(_train_args(kill_root, data_root))
        # after `target` records (0: during imports), and a random moment into the next stage;
        # the first kill follows its record at once, so at least one lands before the run ends
        target, delay = rng.randrange(events), rng.uniform(0.0, stage_s) if kills else 0.0
        while proc.poll() is None and _progress(killed) < target:
            time.sleep(0.01)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        assert proc.wait() in (0, -signal.SIGKILL), proc.communicate()
    if not killed.done:
        assert _cli(_train_args(kill_root, data_root)).wait(timeout=300) == 0
    assert kills >= 1, "no kill landed"
    got, want = _outcome(killed), _outcome(ref)
    assert got[0].keys() == want[0].keys()
    for key in want[0]:
        assert torch.equal(got[0][key], want[0][key]), key
    assert got[1] == want[1]  # every evaluation once, the same episodes and outcomes
    assert got[2] == want[2]  # every epoch once, the same losses


def test_train_refuses_a_run_a_sweep_holds(tmp_path, data_root):
    spec, *_ = resolve("mp1", TASK, 0, "smoke")
    run = RunDir.of(spec.run_id, tmp_path)
    with run_lock(run.weights):  # what a sweep holds while it trains the run
        proc = _cli(_train_args(tmp_path, data_root), text=True)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and err.count("\n") == 1, err
    assert "being trained by another process" in err and f"pid {os.getpid()}" in err
    assert not run.evals.exists()


def test_sigterm_stops_a_sweep_after_checkpointing(tmp_path, data_root):
    exp = tmp_path / "two.toml"
    exp.write_text(
        f'profile = "smoke"\n[[grid]]\nmethods = ["mp1", "simple_dp3"]\ntasks = ["{TASK}"]\n'
        "seeds = [0]\n"
    )
    args = ["sweep", str(exp), "--results", str(tmp_path), "--data", str(data_root)]
    first, *_ = resolve("mp1", TASK, 0, "smoke")
    second, *_ = resolve("simple_dp3", TASK, 0, "smoke")
    proc = _cli(args, text=True)
    deadline = time.time() + 240
    while not RunDir.of(first.run_id, tmp_path).ckpt.exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 3, (out, err)
    assert "sweep stopped by SIGTERM" in err and "run the same command to resume" in err
    assert not RunDir.of(second.run_id, tmp_path).spec.exists()  # the next run never started
