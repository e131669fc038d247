"""An optional logger mirrors what the run folder holds (TensorBoard events, an offline wandb
run); the run folder stays complete without one."""

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.files import read_jsonl
from mp1bench.loggers import make_logger
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir


@pytest.mark.slow
def test_tensorboard_mirrors_losses_and_evaluations(tmp_path, data_root):
    args = ["train", "mp1", "reach", "--profile", "smoke", "--results", str(tmp_path),
            "--data", str(data_root), "logger=tensorboard"]  # fmt: skip
    assert main(args) == 0
    spec, *_ = resolve("mp1", "reach", 0, "smoke")  # logger= is not part of the run id
    run = RunDir.of(spec.run_id, tmp_path)
    events = EventAccumulator(str(run.weights / "tensorboard"))
    events.Reload()
    evals = read_jsonl(run.evals)
    rates = events.Scalars("eval/success_rate")
    assert [(e.step, e.value) for e in rates] == [(r["step"], r["success_rate"]) for r in evals]
    losses = events.Scalars("train/loss")
    assert [e.step for e in losses] == list(range(1, evals[-1]["step"] + 1))
    assert "train/loss_meanflow" in events.Tags()["scalars"]


def test_wandb_runs_offline_in_the_run_folder(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    logger = make_logger("wandb", tmp_path, "abc123def456", {"method": "mp1"})
    logger.log_train(1, {"loss": 1.0})
    logger.log_eval(1, {"success_rate": 0.5, "success": [True, False], "epoch": 0})
    logger.close()
    runs = list((tmp_path / "wandb").glob("offline-run-*-abc123def456"))
    assert len(runs) == 1 and any(runs[0].glob("*.wandb"))


def test_unknown_logger_is_a_user_error(tmp_path, monkeypatch):
    monkeypatch.setenv("MP1BENCH_LOGGER", "mlflow")
    with pytest.raises(UserError, match="unknown logger"):
        make_logger("none", tmp_path, "x", {})
