"""Variant reuse compares only what changes an evaluation's numbers: a Slurm run's runtime
items (threads, device, inference path) do not make its own setting evaluated again."""

import pytest
import torch

from mp1bench.evaluate import runs
from mp1bench.evaluate.runs import RunEvaluator, evaluate_variants
from mp1bench.profiles import configs_of, resolve
from mp1bench.store import RunDir, append_jsonl, read_jsonl

SLURM_RUNTIME = ["num_threads=4", "device=cpu", "inference_path=fast", "logger=tensorboard"]


@pytest.fixture
def finished(tmp_path, monkeypatch):
    """Return (run, policy config, evaluator, evaluated) of a dp3 run trained as RunJob trains
    it under Slurm, its final evaluation recorded; `evaluated` lists the variants evaluated."""
    spec = resolve("dp3", "door-open", 0, "cpu")[0]
    pcfg, cfg = configs_of(spec, SLURM_RUNTIME)
    run = RunDir.of(spec.run_id, tmp_path)
    append_jsonl(run.evals, {"epoch": cfg.epochs, "success_rate": 0.7, "success": [1, 0]})
    evaluated = []

    def evaluate_as(model, v_pcfg, evaluator):
        evaluated.append((v_pcfg.ddim_steps, evaluator.cfg.device, evaluator.cfg.num_threads))
        return {"success_rate": 0.1}

    monkeypatch.setattr(runs, "evaluate_as", evaluate_as)
    return run, pcfg, RunEvaluator(spec, cfg, torch.device("cpu"), tmp_path), evaluated


def test_the_runs_own_setting_is_reused_under_slurms_runtime_items(finished):
    run, pcfg, evaluator, evaluated = finished
    variants = {"ddim=10": ("ddim_steps=10",), "ddim=2": ("ddim_steps=2",)}
    assert evaluate_variants(run, None, pcfg, evaluator, variants) == ["ddim=10", "ddim=2"]
    own = read_jsonl(run.extra_evals / "ddim=10.jsonl")[0]
    assert own["reused"] == "final evaluation" and own["success_rate"] == 0.7
    # the other is evaluated, on the run's own device and threads
    assert evaluated == [(2, "cpu", 4)]
    assert read_jsonl(run.extra_evals / "ddim=2.jsonl")[0]["success_rate"] == 0.1
