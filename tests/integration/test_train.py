"""The training loop end to end on a real env: run folder, resume after SIGKILL, NaN guard,
and the rollout machinery driven by the scripted expert."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.data.demos import eval_seed
from mp1bench.evaluate import expert_actor, rollout
from mp1bench.files import read_jsonl
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir

pytestmark = pytest.mark.slow


def test_scripted_expert_through_rollout_succeeds():
    suite, info = registry.find_task("button-press")
    env = suite.make_env("button-press", 1, 64)
    try:
        res = rollout(
            env,
            expert_actor(env, suite.expert("button-press")),
            [eval_seed(0, e) for e in range(10)],
            1,
            info.success_rule,
        )
    finally:
        env.close()
    assert sum(res.success) >= 9, res.success


def run_cli(args, env_extra):
    env = {**os.environ, **env_extra, "TQDM_DISABLE": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "mp1bench", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def smoke_args(results, data_root):
    """The command line of the smoke run of MP1 on reach used by these tests."""
    return ["train", "mp1", "reach", "--profile", "smoke", "--results", str(results),
            "--data", str(data_root)]  # fmt: skip


def test_smoke_run_resumes_after_sigkill(tmp_path, data_root):
    results = tmp_path / "results"
    args = smoke_args(results, data_root)
    spec, _, cfg, _ = resolve("mp1", "reach", 0, "smoke")
    run = RunDir.of(spec.run_id, results)
    proc = run_cli(args, {})
    deadline = time.time() + 240
    while not run.ckpt.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = torch.load(run.ckpt, weights_only=True)["epoch"]
    assert not run.done
    proc = run_cli(args, {})
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert run.path.name in out and "top-5 success" in out
    epochs = [r["epoch"] for r in read_jsonl(run.evals)]
    assert epochs == [0, 1, 2]  # every evaluation epoch exactly once
    trained = [r["epoch"] for r in read_jsonl(run.train_log)]
    assert all(trained.count(e) == 1 for e in range(killed_at + 1)), (killed_at, trained)
    assert sorted(set(trained)) == list(range(cfg.epochs + 1))
    summary = json.loads(run.summary.read_text())
    assert summary["profile"] == "smoke" and summary["eval_episodes"] == 2
    assert json.loads(run.spec.read_text())["run_id"] == spec.run_id
    assert not run.ckpt.exists() and run.final.exists()
    # a finished run is not trained again
    assert main([*args]) == 0
    check_variants(spec, results, data_root, summary)


def _outcome(rec):
    return {k: rec[k] for k in ("seeds", "success", "success_step", "steps", "mean_reward")}


def check_variants(spec, results, data_root, summary):
    """The run evaluated ablations' NFE variants of its spec while its weights were in
    memory: nfe=1 (its own setting) took the final evaluation's record, and each record
    equals an evaluation of the saved weights under the variant's settings."""
    from mp1bench.pretrained import evaluate_weights

    run = RunDir.of(spec.run_id, results)
    assert sorted(summary["variants"]) == ["nfe=1", "nfe=10", "nfe=2", "nfe=4"]
    final = read_jsonl(run.evals)[-1]
    reused = read_jsonl(run.extra_evals / "nfe=1.jsonl")[0]
    assert reused["reused"] == "final evaluation" and _outcome(reused) == _outcome(final)
    for name in ("nfe=1", "nfe=2"):
        fresh = evaluate_weights(spec.run_id, [name], results=results)  # the weights alone
        assert _outcome(fresh) == _outcome(read_jsonl(run.extra_evals / f"{name}.jsonl")[0])
        assert fresh["nfe"] == int(name.split("=")[1])


def test_nan_loss_writes_error_json(tmp_path, data_root, monkeypatch, capsys):
    from mp1bench.policies.mp1 import MP1Policy

    original = MP1Policy.compute_loss

    def poisoned(self, batch):
        loss, logs = original(self, batch)
        return loss * float("nan"), logs

    monkeypatch.setattr(MP1Policy, "compute_loss", poisoned)
    code = main(smoke_args(tmp_path, data_root))
    assert code != 0
    spec, *_ = resolve("mp1", "reach", 0, "smoke")
    error = json.loads(RunDir.of(spec.run_id, tmp_path).error.read_text())
    assert "NonFiniteLoss" in error["error"] and "nan" in error["error"]
    assert not RunDir.of(spec.run_id, tmp_path).done
    assert "run failed" in capsys.readouterr().err


def test_unknown_task_one_line(capsys):
    assert main(["train", "mp1", "door-opn"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Did you mean 'door-open'" in err


def test_sigterm_during_demo_generation_stops_before_training(tmp_path, monkeypatch):
    from mp1bench.data import demos
    from mp1bench.train import Preempted, Trainer

    original, calls = demos.record_episode, []

    def signalled(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:  # recorded by the trainer's handler, as a sweep's SIGTERM is
            os.kill(os.getpid(), signal.SIGTERM)
        return original(*args, **kwargs)

    monkeypatch.setattr(demos, "record_episode", signalled)
    spec, *_ = resolve("mp1", "reach", 0, "smoke")
    with pytest.raises(Preempted, match="before the first epoch"):
        Trainer(spec, tmp_path / "results", tmp_path / "data", progress=False)()
    assert len(calls) == 1  # stopped before the second of the smoke profile's 2 demos
    assert not list((tmp_path / "data").rglob("*.zarr"))  # nothing half-written
    run = RunDir.of(spec.run_id, tmp_path / "results")
    assert not run.ckpt.exists() and not run.done and not run.error.exists()


def test_the_final_weights_are_evaluated_on_held_out_episodes_once(tmp_path, data_root):
    """train.final_episodes=N: after training, the final EMA weights on N episodes from
    FINAL_FIRST_EPISODE (seeds no periodic evaluation uses), recorded as variant finalN; a
    setting of its own in the run id, and a second train call evaluates nothing again."""
    from mp1bench.config import FINAL_FIRST_EPISODE

    args = [*smoke_args(tmp_path, data_root), "final_episodes=2"]
    assert main(args) == 0
    spec, *_ = resolve("mp1", "reach", 0, "smoke", ["final_episodes=2"])
    assert spec.run_id != resolve("mp1", "reach", 0, "smoke")[0].run_id
    run = RunDir.of(spec.run_id, tmp_path)
    summary = json.loads(run.summary.read_text())
    assert "final2" in summary["variants"]
    (held_out,) = read_jsonl(run.extra_evals / "final2.jsonl")
    want = [eval_seed(0, e) for e in range(FINAL_FIRST_EPISODE, FINAL_FIRST_EPISODE + 2)]
    assert held_out["seeds"] == want and len(held_out["success"]) == 2
    assert not set(want) & {s for ev in read_jsonl(run.evals) for s in ev["seeds"]}
    assert main(args) == 0 and len(read_jsonl(run.extra_evals / "final2.jsonl")) == 1
