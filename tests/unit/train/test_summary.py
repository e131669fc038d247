"""summary.json of a finished run: what ran, its evaluations and scores, its cost and where, as
the record type reads it back; never written while an evaluation it implies is missing."""

import dataclasses
from datetime import datetime
from types import SimpleNamespace

import pytest
from torch import nn

from mp1bench.config import to_dict
from mp1bench.profiles import load_profile, resolve
from mp1bench.records import SCHEMA, Evaluation, RunRecords, Summary
from mp1bench.train.summary import run_summary


@pytest.fixture
def trainer(tmp_path):
    spec, pcfg, cfg, _ = resolve("mp1", "reach", 0, "smoke")  # evaluated at epochs 0, 1, 2
    records = RunRecords.of(spec.run_id, tmp_path)
    return SimpleNamespace(
        spec=spec, pcfg=pcfg, cfg=cfg, records=records, demo_digest="d1g", device="cpu"
    )


def evaluate(trainer, epoch, success, ms):
    rate = sum(success) / len(success)
    ev = Evaluation.of(
        {"epoch": epoch, "success": success, "success_rate": rate}, infer_ms_median=ms
    )
    trainer.records.append_evaluation(ev)


def model():
    net = nn.Linear(2, 3)
    net.nfe = 1
    return net


def test_the_summary_holds_the_runs_scores_cost_and_settings(trainer):
    for epoch, success, ms in [(0, [0, 0], 1.0), (1, [1, 0], 6.0), (2, [1, 1], 2.0)]:
        evaluate(trainer, epoch, success, ms)
    summary = run_summary(trainer, model(), step=12, wall=3.5)
    assert Summary.read(summary.record(), "s") == dataclasses.replace(summary, schema=SCHEMA)
    assert (summary.run_id, summary.method, summary.task) == (trainer.spec.run_id, "mp1", "reach")
    assert summary.profile == "smoke"
    assert summary.profile_deviations == tuple(load_profile("smoke").deviations)
    assert (summary.epochs, summary.steps, summary.eval_episodes) == (2, 12, 2)
    assert summary.eval_epochs == (0, 1, 2) and summary.success_rates == (0.0, 0.5, 1.0)
    assert (summary.top5_mean, summary.final, summary.best) == (0.5, 1.0, 1.0)
    assert summary.infer_ms_median == 2.0  # the median over the evaluations
    assert (summary.nfe, summary.n_params, summary.wall_s) == (1, 9, 3.5)
    assert (summary.demo_digest, summary.device, summary.precision) == ("d1g", "cpu", "fp32")
    assert "host" in summary.where and datetime.fromisoformat(summary.finished_at).tzinfo
    assert summary.policy_config == to_dict(trainer.pcfg)
    assert summary.train_config == to_dict(trainer.cfg) and summary.variants == ()


def test_a_run_missing_an_evaluation_is_never_summarised(trainer):
    evaluate(trainer, 0, [0, 0], 1.0)
    evaluate(trainer, 2, [1, 1], 1.0)
    with pytest.raises(RuntimeError, match=r"evaluations of epochs \[1\] are not recorded"):
        run_summary(trainer, model(), step=12, wall=3.5)
