"""Evaluation envs stepped in worker processes (`eval_workers`) give the in-process evaluation's
per-episode results on a real Meta-World task: the same seeds, steps, rewards and successes."""

import os
import signal

import pytest
import torch

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.evaluate.evaluator import RunEvaluator
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy
from mp1bench.profiles import configs_of, resolve
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.train import trainer

pytestmark = pytest.mark.slow
TASK = "door-open"
SETTINGS = ["episode_length=45", "eval_episodes=3", "eval_batch=3"]
PER_EPISODE = ("success", "success_rate", "seeds", "success_step", "steps", "mean_reward")


def test_worker_processes_give_the_in_process_episodes(tmp_path):
    spec = resolve("dp3", TASK, 0, "smoke", SETTINGS)[0]
    _, info = registry.find_task(TASK)
    pcfg, cfg = configs_of(spec)
    shapes = Shapes(
        num_points=cfg.num_points,
        agent_pos_dim=info.agent_pos_dim,
        action_dim=info.action_dim,
        horizon=cfg.horizon,
        n_obs_steps=cfg.n_obs_steps,
        n_action_steps=cfg.n_action_steps,
    )
    policy = build_policy("dp3", shapes, "smoke", "cpu", {"dp3": {"ddim_steps": 2}})
    records = {}
    for workers in (1, 2):
        _, cfg = configs_of(spec, [f"eval_workers={workers}"])
        evaluator = RunEvaluator(spec, cfg, torch.device("cpu"), tmp_path, progress=False)
        envs = evaluator.make_envs()
        assert len(envs) == 3 and (workers == 1) != hasattr(envs[0], "submit_chunk")
        try:
            records[workers] = evaluator.evaluate(policy, envs)
        finally:
            for env in envs:
                env.close()
    assert records[1]["steps"] == [45, 45, 45]  # the episode length reached every worker
    assert {k: records[2][k] for k in PER_EPISODE} == {k: records[1][k] for k in PER_EPISODE}


def _train_with_workers(tmp_path, data_root, monkeypatch, at_epoch_1):
    """Train mp1 on reach (smoke, two evaluation workers), calling `at_epoch_1(workers)` just
    before the evaluation of epoch 1 (the workers made for epoch 0's are still in use);
    return main's exit status."""
    original = trainer.Trainer._evaluate_if_due

    def evaluate(self, loop, epoch, loss, bar):
        if epoch == 1 and loop.envs:
            at_epoch_1(sorted({env.worker.proc.pid for env in loop.envs}))
        return original(self, loop, epoch, loss, bar)

    monkeypatch.setattr(trainer.Trainer, "_evaluate_if_due", evaluate)
    monkeypatch.setattr(trainer, "SIGNAL_GRACE_S", 0.2)
    args = ["train", "mp1", "reach", "--profile", "smoke", "eval_workers=2"]
    return main([*args, "--results", str(tmp_path), "--data", str(data_root)])


def _errors(capsys):
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("mp1bench:")]


def test_a_worker_killed_between_evaluations_fails_the_run_in_one_line(
    tmp_path, data_root, capsys, monkeypatch
):
    code = _train_with_workers(
        tmp_path, data_root, monkeypatch, lambda pids: os.kill(pids[0], signal.SIGKILL)
    )
    errors = _errors(capsys)
    assert code == 1 and len(errors) == 1, errors
    assert "run failed: WorkerLost: evaluation worker pid" in errors[0]
    assert "(killed by SIGKILL)" in errors[0]


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_to_the_process_group_checkpoints_as_with_one_worker(
    sig, tmp_path, data_root, capsys, monkeypatch
):
    """As `kill -TERM -- -PGID` or Ctrl-C do: the workers and the run get the signal. Ctrl-C:
    the workers ignore it, epoch 1's evaluation finishes and is checkpointed, exit 3 or 130 as
    with one worker (which one depends on where the signal lands); SIGTERM stops the workers:
    the run keeps epoch 0's checkpoint and exits 3. Either way the same command resumes and
    finishes."""

    def send(pids):
        for pid in [*pids, os.getpid()]:
            os.kill(pid, getattr(signal, sig))

    code = _train_with_workers(tmp_path, data_root, monkeypatch, send)
    errors = _errors(capsys)
    run = RunDir.of(resolve("mp1", "reach", 0, "smoke")[0].run_id, tmp_path)
    if sig == "SIGINT":  # caught by the run's signal handler (exit 3) or, when it lands
        # outside it, a KeyboardInterrupt (exit 130): one line saying how to resume either way
        assert code in (3, 130) and len(errors) == 1, errors
        assert "run the same command again" in errors[0], errors
        assert run.load_checkpoint()["epoch"] == 1
    else:
        assert code == 3 and len(errors) == 1, errors
        assert errors[0].startswith("mp1bench: stopped: signal 15 at epoch 1 stopped its")
        assert "resumes from its last checkpoint, epoch 0" in errors[0]
        assert run.load_checkpoint()["epoch"] == 0
    monkeypatch.undo()
    args = ["train", "mp1", "reach", "--profile", "smoke", "eval_workers=2"]
    assert main([*args, "--results", str(tmp_path), "--data", str(data_root)]) == 0
    assert [
        e["epoch"] for e in [e.record() for e in RunRecords(run.path.name, run).evaluations()]
    ] == [0, 1, 2]
