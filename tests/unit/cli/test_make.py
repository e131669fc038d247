"""The commands that make data and runs, training stubbed: `train`'s summary line and its exit
statuses, inference-only settings kept out of the run id, the run lock; `demos` and `eval`."""

from types import SimpleNamespace

import pytest

from mp1bench import train as train_module
from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import run_lock
from mp1bench.runner import run as run_module

SUMMARY = {
    "eval_epochs": [0, 1, 2],
    "success_rates": [0.0, 0.5, 1.0],
    "top5_mean": 0.5,
    "final": 1.0,
    "infer_ms_median": 3.25,
    "wall_s": 12.4,
}
VARIANTS = {"nfe=4": ("nfe=4",)}


@pytest.fixture
def trained(monkeypatch):
    """Stub `mp1bench.train.train`: return its record of calls; set `.error` to make it raise."""
    stub = SimpleNamespace(calls=[], error=None)

    def fake_train(spec, **kwargs):
        stub.calls.append((spec, kwargs))
        if stub.error is not None:
            raise stub.error
        return SUMMARY

    monkeypatch.setattr(train_module, "train", fake_train)
    monkeypatch.setattr(run_module, "runtime_variants", lambda spec: VARIANTS)  # no grid expansion
    return stub


def train_args(tmp_path, *extra):
    return ["train", "mp1", "reach", "--profile", "smoke", "--results", str(tmp_path), *extra]


def test_train_prints_the_summary_line_and_keeps_runtime_settings_out_of_the_id(
    trained, tmp_path, capsys
):
    assert main(train_args(tmp_path, "nfe=2")) == 0
    out = capsys.readouterr().out
    spec = resolve("mp1", "reach", 0, "smoke")[0]
    assert f"run {spec.run_id}: " in out  # nfe=2 is inference-only: the same run
    assert "runtime settings (not part of the run id): policy.nfe=2" in out
    assert "top-5 success 0.500, final 1.000; per-epoch success 0:0.00, 1:0.50, 2:1.00" in out
    assert "3.2 ms per action chunk; 12 s" in out and "[smoke profile, reduced" in out
    ((called, kwargs),) = trained.calls
    assert called == spec and kwargs["runtime"] == ["policy.nfe=2"]
    assert kwargs["variants"] == VARIANTS  # the grids' in-run variants, evaluated in the run
    assert kwargs["results"] == str(tmp_path)


@pytest.mark.parametrize(
    "error, code, words",
    [
        (train_module.NonFiniteLoss("loss is nan"), 1, "run failed: loss is nan (see "),
        (train_module.Preempted("SIGTERM"), 3, "stopped: SIGTERM; run the same command again"),
        (RuntimeError("plugin bug\nmore"), 1, "run failed: RuntimeError: plugin bug (traceback in"),
        (UserError("bad demos"), 2, "error: bad demos"),
    ],
)
def test_train_failures_are_one_line_with_their_exit_status(
    trained, tmp_path, capsys, error, code, words
):
    trained.error = error
    assert main(train_args(tmp_path)) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err


def test_train_refuses_a_run_another_process_trains(trained, tmp_path, capsys):
    spec = resolve("mp1", "reach", 0, "smoke")[0]
    with run_lock(RunDir.of(spec.run_id, tmp_path).weights):
        assert main(train_args(tmp_path)) == 2
    assert "is being trained by another process (" in capsys.readouterr().err
    assert trained.calls == []


def test_demos_passes_its_options_and_prints_the_store(monkeypatch, tmp_path, capsys):
    from mp1bench.data import demos

    calls = []
    monkeypatch.setattr(demos, "generate_demos", lambda *a, **k: calls.append((a, k)) or "S")
    assert (
        main(
            ["demos", "push", "--n", "3", "--points", "64", "--seed", "2", "--data", str(tmp_path)]
        )
        == 0
    )
    assert calls == [(("push",), {"n": 3, "points": 64, "seed": 2, "root": str(tmp_path)})]
    assert capsys.readouterr().out == "S\n"


def test_eval_reports_success_nfe_and_time(monkeypatch, capsys):
    from mp1bench import pretrained

    rec = {
        "run_id": "abc",
        "success": [True, False, 1.0, 0.0],
        "success_rate": 0.5,
        "nfe": 2,
        "infer_ms_median": 4.04,
    }
    calls = []
    monkeypatch.setattr(pretrained, "evaluate_weights", lambda *a, **k: calls.append(a) or rec)
    assert main(["eval", "abc", "nfe=2", "--episodes", "4"]) == 0
    assert calls[0][:3] == ("abc", ["nfe=2"], 4)
    assert capsys.readouterr().out == (
        "run abc: success 0.500 over 4 episodes (2 succeeded), nfe 2, 4.0 ms per action chunk\n"
    )
