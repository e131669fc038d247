"""One job run (`run_one`), training stubbed: trained under the run's lock, a busy, failed or
pre-empted run reported without raising (a failure recorded, with its traceback), bad input
on a fresh run leaving nothing, variants re-evaluated from the weights, exit codes; and the
executors' `RunJob` on it, with a local sweep that a signal stops between runs."""

import json
import signal

import pytest

from mp1bench.errors import UserError
from mp1bench.grid import Job
from mp1bench.profiles import resolve
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import run_lock
from mp1bench.runner import executors
from mp1bench.runner import run as run_module
from mp1bench.runner.run import run_one
from mp1bench.train import Preempted

SPEC = resolve("mp1", "reach", 0, "smoke")[0]


class Fake:
    """Records what training and re-evaluation are asked; `error` is raised by either."""

    calls: list = []
    error: Exception | None = None
    on_train = None

    @classmethod
    def train(cls, spec, results, data, runtime, progress, variants):
        locked = RunRecords.of(spec.run_id, results).running()
        cls.calls.append(("train", list(runtime), locked, {"results": results, "data": data}))
        records = RunRecords.of(spec.run_id, results)
        fresh = not records.exists()
        records.write_spec(spec)  # a started run has a folder
        if cls.on_train:
            cls.on_train()
        if isinstance(cls.error, UserError) and fresh:
            records.remove()  # as the trainer does on bad input before any epoch
        if cls.error:
            raise cls.error
        return {"run_id": spec.run_id}

    @classmethod
    def reevaluate(cls, spec, name, runtime, results, progress):
        cls.calls.append(("reevaluate", list(runtime), name))
        if cls.error:
            raise cls.error


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(Fake, "calls", [])
    monkeypatch.setattr(run_module.training, "train", Fake.train)
    monkeypatch.setattr(run_module, "reevaluate", Fake.reevaluate)
    monkeypatch.setattr(run_module, "runtime_variants", lambda spec: {})  # no grid expansion
    return Fake


def test_a_run_trains_under_its_lock(fake, tmp_path):
    out = executors.RunJob(Job(SPEC, "main", "default"), tmp_path, tmp_path / "d", threads=2)()
    assert out == {"run_id": SPEC.run_id, "variant": "default", "status": "done"}
    where = {"results": str(tmp_path), "data": str(tmp_path / "d")}
    assert fake.calls == [("train", ["num_threads=2"], True, where)]
    assert not RunRecords.of(SPEC.run_id, tmp_path).running()


def test_a_run_another_process_holds_is_busy(fake, tmp_path):
    with run_lock(RunDir.of(SPEC.run_id, tmp_path).weights):
        outcome = run_one(Job(SPEC, "main", "default"), tmp_path)
    assert outcome.status == "busy" and "is locked by pid" in outcome.error
    assert outcome.exit_code == 2 and fake.calls == []


def test_a_failed_run_is_recorded_with_its_traceback_and_debug_raises(fake, monkeypatch, tmp_path):
    monkeypatch.setattr(fake, "error", RuntimeError("boom"))
    job, run = Job(SPEC, "main", "default"), RunDir.of(SPEC.run_id, tmp_path)
    out = executors.RunJob(job, tmp_path, None)()
    assert out["status"] == "failed" and out["error"] == "RuntimeError: boom"
    record = json.loads(run.error.read_text())
    assert record["error"] == "RuntimeError: boom" and "Traceback" in record["traceback"]
    assert record["run_id"] == SPEC.run_id and "host" in record["where"]
    assert run_one(job, tmp_path).exit_code == 1
    with pytest.raises(RuntimeError, match="boom"):
        executors.run_debug([job], tmp_path, None)


def test_bad_input_on_a_fresh_run_leaves_nothing_unless_a_sweep_records_it(
    fake, monkeypatch, tmp_path
):
    monkeypatch.setattr(fake, "error", UserError("bad demos"))
    job, records = Job(SPEC, "main", "default"), RunRecords.of(SPEC.run_id, tmp_path)
    said = run_one(job, tmp_path, record_refusals=False)  # a command: the user sees the line
    assert said.status == "refused" and said.exit_code == 2 and isinstance(said.cause, UserError)
    assert not records.exists()
    assert run_one(job, tmp_path).as_dict()["status"] == "failed"  # a sweep: status shows it
    assert records.error() == "UserError: bad demos"


def test_a_preempted_run_is_reported_for_a_later_sweep(fake, monkeypatch, tmp_path):
    monkeypatch.setattr(fake, "error", Preempted("SIGUSR2 at epoch 3"))
    outcome = run_one(Job(SPEC, "main", "default"), tmp_path)
    assert outcome.status == "preempted" and "epoch 3" in outcome.error
    assert outcome.exit_code == 3 and RunRecords.of(SPEC.run_id, tmp_path).error() is None


def test_a_variant_of_a_finished_run_is_only_reevaluated(fake, tmp_path):
    job = Job(SPEC, "nfe", "nfe=2", ("nfe=2",))
    run = RunDir.of(SPEC.run_id, tmp_path)
    assert executors.RunJob(job, tmp_path, None)()["status"] == "done"  # not trained: trains
    assert [c[0] for c in fake.calls] == ["train", "reevaluate"]
    run.summary.write_text("{}")  # finished
    fake.calls.clear()
    assert executors.RunJob(job, tmp_path, None, threads=1)()["status"] == "done"
    assert fake.calls == [("reevaluate", ["nfe=2", "num_threads=1"], "nfe=2")]


def test_a_failed_variant_writes_its_own_error(fake, monkeypatch, tmp_path):
    run = RunDir.of(SPEC.run_id, tmp_path)
    run.path.mkdir(parents=True)
    run.summary.write_text("{}")
    monkeypatch.setattr(fake, "error", ValueError("bad weights"))
    out = executors.RunJob(Job(SPEC, "nfe", "nfe=2", ("nfe=2",)), tmp_path, None)()
    assert out["status"] == "failed" and not run.error.exists()
    assert "bad weights" in RunRecords.of(SPEC.run_id, tmp_path).error("nfe=2")


def test_a_signal_stops_a_local_sweep_between_runs(fake, monkeypatch, tmp_path):
    before = signal.getsignal(signal.SIGTERM)

    def sigterm():  # what the process's SIGTERM runs (called, not sent: a miss fails, not kills)
        signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)

    monkeypatch.setattr(fake, "on_train", sigterm)
    jobs = [Job(resolve("mp1", "reach", s, "smoke")[0], "main", "default") for s in (0, 1, 2)]
    with pytest.raises(executors.SweepStopped, match="SIGTERM: 2 runs not finished") as stopped:
        executors.run_local(jobs, tmp_path, None, progress=False)
    assert [o["status"] for o in stopped.value.outcomes] == ["done"]  # the run in flight ends
    assert len(fake.calls) == 1 and signal.getsignal(signal.SIGTERM) is before
