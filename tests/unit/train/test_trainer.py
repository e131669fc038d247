"""A run killed at any point around a checkpoint (during the evaluation of the checkpoint's
epoch, after its record and before the checkpoint, after the checkpoint), or whose records
are lost while its checkpoint stays, resumes to exactly the records of an uninterrupted run;
a checkpoint of another run is refused."""

from __future__ import annotations

import pytest
import torch

from mp1bench.errors import UserError
from mp1bench.evaluate.evaluator import RunEvaluator
from mp1bench.files import read_json, read_jsonl
from mp1bench.profiles import resolve
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.train import Trainer

TIMING = (
    "eval_s",
    "wall_s",
    "train_cpu_s",
    "infer_ms_median",
    "infer_ms_mean",
    "infer_ms_iqr",
    "infer_ms_batch_median",
)  # noqa: E501


class Killed(BaseException):
    """Stands for SIGKILL at one point of the loop (nothing after it runs)."""


@pytest.fixture
def spec(plugin_entry_points, tmp_path, fake_profile):
    plugin_entry_points("mp1bench.policies", "fake_mlp", "mp1bench_fake:FakeMLPPolicy")
    plugin_entry_points("mp1bench.tasks", "fake", "mp1bench_fake:SUITE")
    prof = fake_profile(epochs=4, eval_every=2, ckpt_every=3)
    return resolve("fake_mlp", "fake-reach", 0, str(prof))[0]


def records(root, spec):
    run = RunDir.of(spec.run_id, root)
    evals = [
        {k: v for k, v in r.items() if k not in TIMING}
        for r in [e.record() for e in RunRecords(run.path.name, run).evaluations()]
    ]
    losses = [(r["epoch"], r["step"], r["loss"]) for r in read_jsonl(run.train_log)]
    return evals, losses, read_json(run.summary)["success_rates"]


@pytest.fixture
def reference(spec, tmp_path):
    root = tmp_path / "reference"
    Trainer(spec, root, tmp_path / "data", progress=False)()
    return records(root, spec)


def _kill_at(monkeypatch, point: str, epoch: int = 2) -> None:
    save, evaluate = RunDir.save_checkpoint, RunEvaluator.evaluate

    def save_checkpoint(self, state):
        if state["epoch"] == epoch and point == "before checkpoint":
            raise Killed
        save(self, state)
        if state["epoch"] == epoch and point == "after checkpoint":
            raise Killed

    def during(self, model, envs=None, seeds=None, tag=""):
        if tag == f"epoch{epoch}":
            raise Killed
        return evaluate(self, model, envs, seeds, tag)

    monkeypatch.setattr(RunDir, "save_checkpoint", save_checkpoint)
    if point == "during evaluation":
        monkeypatch.setattr(RunEvaluator, "evaluate", during)


@pytest.mark.parametrize(
    "point", ["during evaluation", "before checkpoint", "after checkpoint", "records lost"]
)
def test_a_killed_run_resumes_to_the_records_of_an_uninterrupted_one(
    spec, reference, tmp_path, monkeypatch, point
):
    root, data = tmp_path / "killed", tmp_path / "data"
    with monkeypatch.context() as m:
        _kill_at(m, "after checkpoint" if point == "records lost" else point)
        with pytest.raises(Killed):
            Trainer(spec, root, data, progress=False)()
    run = RunDir.of(spec.run_id, root)
    assert run.ckpt.exists() and not run.done
    if point == "records lost":  # the records folder went (a fresh clone), the weights stayed
        run.evals.unlink()
        run.train_log.unlink()
    Trainer(spec, root, data, progress=False)()
    assert records(root, spec) == reference


def test_a_checkpoint_of_another_run_is_refused(spec, tmp_path):
    root, data = tmp_path / "r", tmp_path / "data"
    Trainer(spec, root, data, progress=False)._start_loop()  # writes nothing but demos
    run = RunDir.of(spec.run_id, root)
    run.save_checkpoint({"run_id": "0123456789ab", "epoch": 0})
    with pytest.raises(UserError, match="0123456789ab's checkpoint"):
        Trainer(spec, root, data, progress=False)()
    assert torch.load(run.ckpt, weights_only=True)["run_id"] == "0123456789ab"  # kept


def test_checkpoints_also_follow_the_wall_clock(spec, tmp_path, monkeypatch):
    saved = []
    save = RunDir.save_checkpoint

    def counting(self, state):
        saved.append(state["epoch"])
        save(self, state)

    monkeypatch.setattr(RunDir, "save_checkpoint", counting)
    data = tmp_path / "data"
    Trainer(spec, tmp_path / "by-epoch", data, progress=False)()
    assert saved == [0, 2, 3, 4]  # evaluated (0, 2, 4), every ckpt_every=3 epochs, the last
    saved.clear()
    clock = iter(range(0, 10**6, 3600))  # every read of the clock is an hour later
    monkeypatch.setattr("mp1bench.train.trainer.time.perf_counter", lambda: next(clock))
    Trainer(spec, tmp_path / "by-time", data, runtime=["ckpt_every_min=30"], progress=False)()
    assert saved == [0, 1, 2, 3, 4]  # each epoch is more than 30 minutes after the last save


def test_evaluations_count_the_training_cpu_time_across_a_resume(spec, tmp_path, monkeypatch):
    """train_cpu_s counts only training epochs' CPU time (not evaluations, not pauses) and
    carries over a checkpoint; resumed from a checkpoint without it, a run claims none."""
    clock = iter(range(10**6))  # every read of the CPU clock is one second later
    monkeypatch.setattr("time.process_time", lambda: float(next(clock)))
    root, data = tmp_path / "r", tmp_path / "data"
    with monkeypatch.context() as m:
        _kill_at(m, "after checkpoint")
        with pytest.raises(Killed):
            Trainer(spec, root, data, progress=False)()
    Trainer(spec, root, data, progress=False)()
    run = RunDir.of(spec.run_id, root)
    assert [
        (r["epoch"], r["train_cpu_s"])
        for r in [e.record() for e in RunRecords(run.path.name, run).evaluations()]
    ] == [(0, 1), (2, 3), (4, 5)]
    assert read_json(run.summary)["train_cpu_s"] == 5  # the run's five epochs, one second each

    old = tmp_path / "old"
    with monkeypatch.context() as m:
        _kill_at(m, "after checkpoint")
        with pytest.raises(Killed):
            Trainer(spec, old, data, progress=False)()
    run = RunDir.of(spec.run_id, old)
    state = torch.load(run.ckpt, weights_only=False)
    del state["train_cpu_s"]  # a checkpoint written before the field existed
    run.save_checkpoint(state)
    Trainer(spec, old, data, progress=False)()
    assert [
        "train_cpu_s" in r
        for r in [e.record() for e in RunRecords(run.path.name, run).evaluations()]
    ] == [True, True, False]
    assert read_json(run.summary)["train_cpu_s"] is None
