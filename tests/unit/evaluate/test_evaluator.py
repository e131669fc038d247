"""Variant reuse compares only what changes an evaluation's numbers: a Slurm run's runtime
items (threads, device, inference path) do not make its own setting evaluated again."""

import pytest
import torch

from mp1bench.evaluate import evaluator
from mp1bench.evaluate.evaluator import RunEvaluator, evaluate_variants
from mp1bench.profiles import configs_of, resolve
from mp1bench.records import Evaluation, RunRecords
from mp1bench.records.layout import RunDir

SLURM_RUNTIME = ["num_threads=4", "device=cpu", "inference_path=fast", "logger=tensorboard"]


@pytest.fixture
def finished(tmp_path, monkeypatch):
    """Return (run, policy config, evaluator, evaluated) of a dp3 run trained as RunJob trains
    it under Slurm, its final evaluation recorded; `evaluated` lists the variants evaluated."""
    spec = resolve("dp3", "door-open", 0, "cpu")[0]
    pcfg, cfg = configs_of(spec, SLURM_RUNTIME)
    run = RunDir.of(spec.run_id, tmp_path)
    records = RunRecords(spec.run_id, run)
    final = {"epoch": cfg.epochs, "success_rate": 0.5, "success": [True, False], "seeds": [1, 3]}
    records.append_evaluation(Evaluation.of(final))
    evaluated = []

    def evaluate_as(model, v_pcfg, evaluator):
        evaluated.append((v_pcfg.ddim_steps, evaluator.cfg.device, evaluator.cfg.num_threads))
        return {"success_rate": 0.0, "success": [False, False], "seeds": [1, 3]}

    monkeypatch.setattr(evaluator, "evaluate_as", evaluate_as)
    return records, pcfg, RunEvaluator(spec, cfg, torch.device("cpu"), tmp_path), evaluated


def test_the_runs_own_setting_is_reused_under_slurms_runtime_items(finished):
    records, pcfg, evaluator, evaluated = finished
    variants = {"ddim=10": ("ddim_steps=10",), "ddim=2": ("ddim_steps=2",)}
    assert evaluate_variants(records, None, pcfg, evaluator, variants) == ["ddim=10", "ddim=2"]
    own = records.variant("ddim=10")
    assert own.reused == "final evaluation" and own.success_rate == 0.5
    assert own.name == "ddim=10" and own.run_id == records.run_id
    # the other is evaluated, on the run's own device and threads
    assert evaluated == [(2, "cpu", 4)]
    assert records.variant("ddim=2").success_rate == 0.0
    # a second pass finds both recorded and evaluates nothing
    evaluate_variants(records, None, pcfg, evaluator, variants)
    assert evaluated == [(2, "cpu", 4)]
