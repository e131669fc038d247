"""Typed records: an evaluation or summary reads back what was written, version-0 records
read the same way, and a corrupt one is refused naming its file."""

from __future__ import annotations

import math

import pytest

from mp1bench.errors import UserError
from mp1bench.records import SCHEMA, Evaluation, Summary

OLD_EVAL = {  # a version-0 line of a "final" task: a step for an episode that failed
    "epoch": 3, "step": 252, "success": [True, False], "success_rate": 0.5, "seeds": [1, 3],
    "success_step": [40, 12], "steps": [200, 200], "mean_reward": 1.5, "nfe": 1,
    "infer_ms_median": 7.0, "eval_s": 3.2, "wall_s": 10.0, "train_loss": 0.1, "lr": 1e-4,
}  # fmt: skip


def test_an_evaluation_round_trips_and_drops_the_step_of_a_failure():
    ev = Evaluation.read(OLD_EVAL, "old")
    assert ev.schema == 0 and ev.success_step == (40, None) and (ev.k, ev.n) == (1, 2)
    again = Evaluation.read(ev.record(), "new")
    assert again.schema == SCHEMA and again.success_step == (40, None)
    assert again.record() == {**ev.record(), "schema": SCHEMA}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"success_rate": 0.9}, "does not match its 2 episodes"),
        ({"success_rate": "0.5"}, "not a number"),
        ({"epoch": "3"}, "not an evaluation record"),
        ({"success": "yes"}, "not a list"),
        ({"step": [1]}, "not a number"),
    ],
)
def test_a_corrupt_evaluation_is_refused(change, match):
    with pytest.raises(UserError, match=match):
        Evaluation.read({**OLD_EVAL, **change}, "evals.jsonl line 1")


SUMMARY = {
    "run_id": "0123456789ab", "method": "mp1", "task": "reach", "seed": 0, "profile": "cpu",
    "epochs": 15, "steps": 1008, "eval_episodes": 10, "eval_epochs": [0, 15],
    "success_rates": [0.0, 0.5], "top5_mean": 0.25, "final": 0.5, "best": 0.5,
}  # fmt: skip


@pytest.mark.parametrize("bad", [None, [], "0.6", {"x": 1}])
def test_a_summary_with_a_bad_score_is_refused(bad):
    assert Summary.read(SUMMARY, "s").top5_mean == 0.25
    with pytest.raises(UserError, match="summary.json"):
        Summary.read({**SUMMARY, "top5_mean": bad}, "summary.json")
    missing = {k: v for k, v in SUMMARY.items() if k != "top5_mean"}
    with pytest.raises(UserError, match="no top5_mean"):
        Summary.read(missing, "summary.json")
    assert math.isnan(Summary.read(SUMMARY, "s").wall_s)
