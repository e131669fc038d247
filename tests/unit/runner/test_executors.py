"""The executors' handling of one run, training stubbed: trained under the run's lock, a busy,
failed or pre-empted run reported (error.json written) without raising, variants re-evaluated,
and a local sweep that a signal stops between runs."""

import json
import signal

import pytest

from mp1bench.grid import Job
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import is_locked, run_lock
from mp1bench.runner import executors
from mp1bench.train import Preempted

SPEC = resolve("mp1", "reach", 0, "smoke")[0]


class FakeTrainer:
    """Records what it is asked; `error` is raised by a training (or a re-evaluation)."""

    calls: list = []
    error: Exception | None = None
    on_train = None

    def __init__(self, spec, runtime=(), variants=None, **where):
        self.spec, self.runtime, self.where = spec, list(runtime), where
        self.locked = is_locked(RunDir.of(spec.run_id, where["results"]).weights)

    def __call__(self):
        self.calls.append(("train", self.runtime, self.locked, self.where))
        if FakeTrainer.on_train:
            FakeTrainer.on_train()
        if self.error:
            raise self.error

    def reevaluate(self, variant):
        self.calls.append(("reevaluate", self.runtime, variant))
        if self.error:
            raise self.error


@pytest.fixture
def trainer(monkeypatch):
    monkeypatch.setattr(FakeTrainer, "calls", [])
    monkeypatch.setattr(executors, "Trainer", FakeTrainer)
    monkeypatch.setattr(executors, "runtime_variants", lambda spec: {})  # no grid expansion
    return FakeTrainer


def test_a_run_trains_under_its_lock(trainer, tmp_path):
    out = executors.RunJob(Job(SPEC, "main", "default"), tmp_path, tmp_path / "d", threads=2)()
    assert out == {"run_id": SPEC.run_id, "variant": "default", "status": "done"}
    where = {"results": str(tmp_path), "data": str(tmp_path / "d"), "progress": False}
    assert trainer.calls == [("train", ["num_threads=2"], True, where)]
    assert not is_locked(RunDir.of(SPEC.run_id, tmp_path).weights)


def test_a_run_another_process_holds_is_busy(trainer, tmp_path):
    with run_lock(RunDir.of(SPEC.run_id, tmp_path).weights):
        out = executors.RunJob(Job(SPEC, "main", "default"), tmp_path, None)()
    assert out["status"] == "busy" and "is locked by pid" in out["error"]
    assert trainer.calls == []


def test_a_failed_run_writes_error_json_once_and_debug_raises(trainer, monkeypatch, tmp_path):
    monkeypatch.setattr(trainer, "error", RuntimeError("boom"))
    job, run = Job(SPEC, "main", "default"), RunDir.of(SPEC.run_id, tmp_path)
    out = executors.RunJob(job, tmp_path, None)()
    assert out["status"] == "failed" and out["error"] == "RuntimeError: boom"
    record = json.loads(run.error.read_text())
    assert record["error"] == "RuntimeError: boom" and "Traceback" in record["traceback"]
    run.error.write_text('{"error": "the trainer\'s own record"}')
    executors.RunJob(job, tmp_path, None)()
    assert "own record" in run.error.read_text()  # the trainer's record is kept
    with pytest.raises(RuntimeError, match="boom"):
        executors.run_debug([job], tmp_path, None)


def test_a_preempted_run_is_reported_for_a_later_sweep(trainer, monkeypatch, tmp_path):
    monkeypatch.setattr(trainer, "error", Preempted("SIGUSR2 at epoch 3"))
    out = executors.RunJob(Job(SPEC, "main", "default"), tmp_path, None)()
    assert out["status"] == "preempted" and "epoch 3" in out["error"]
    assert not RunDir.of(SPEC.run_id, tmp_path).error.exists()


def test_a_variant_of_a_finished_run_is_only_reevaluated(trainer, tmp_path):
    job = Job(SPEC, "nfe", "nfe=2", ("nfe=2",))
    run = RunDir.of(SPEC.run_id, tmp_path)
    assert executors.RunJob(job, tmp_path, None)()["status"] == "done"  # not trained: trains
    assert [c[0] for c in trainer.calls] == ["train", "reevaluate"]
    run.path.mkdir(parents=True, exist_ok=True)
    run.summary.write_text("{}")  # finished
    trainer.calls.clear()
    assert executors.RunJob(job, tmp_path, None, threads=1)()["status"] == "done"
    assert trainer.calls == [("reevaluate", ["nfe=2", "num_threads=1"], "nfe=2")]


def test_a_failed_variant_writes_its_own_error(trainer, monkeypatch, tmp_path):
    run = RunDir.of(SPEC.run_id, tmp_path)
    run.path.mkdir(parents=True)
    run.summary.write_text("{}")
    monkeypatch.setattr(trainer, "error", ValueError("bad weights"))
    out = executors.RunJob(Job(SPEC, "nfe", "nfe=2", ("nfe=2",)), tmp_path, None)()
    assert out["status"] == "failed" and not run.error.exists()
    assert "bad weights" in run.variant_error("nfe=2").read_text()


def test_a_signal_stops_a_local_sweep_between_runs(trainer, monkeypatch, tmp_path):
    before = signal.getsignal(signal.SIGTERM)

    def sigterm():  # what the process's SIGTERM runs (called, not sent: a miss fails, not kills)
        signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)

    monkeypatch.setattr(trainer, "on_train", sigterm)
    jobs = [Job(resolve("mp1", "reach", s, "smoke")[0], "main", "default") for s in (0, 1, 2)]
    with pytest.raises(executors.SweepStopped, match="SIGTERM: 2 runs not finished") as stopped:
        executors.run_local(jobs, tmp_path, None, progress=False)
    assert [o["status"] for o in stopped.value.outcomes] == ["done"]  # the run in flight ends
    assert len(trainer.calls) == 1 and signal.getsignal(signal.SIGTERM) is before
