"""The words `status` prints after a run's state: its score, its evaluations so far, or that a
finished run is incomplete and not scored."""

from mp1bench.runner.status import describe


def test_a_part_way_run_shows_its_evaluations_and_a_done_one_its_score():
    partial = {
        "state": "partial",
        "evals": 10,
        "expected": 14,
        "last_step": 6048,
        "last_success": 0.85,
    }
    assert describe(partial) == "evaluations 10/14, last at step 6,048: 0.85"
    trained = {**partial, "epoch": 101, "epochs": 239}  # the training log is ahead of the evals
    assert describe(trained) == "epoch 101/239, evaluations 10/14, last at step 6,048: 0.85"
    soon = describe({**trained, "left_h": 0.25})
    assert soon.endswith("0.85, about 15 min left at this machine's pace")
    assert describe({**trained, "left_h": 1.42}).endswith("about 1.4 h left at this machine's pace")
    done = {"state": "done", "evals": 6, "expected": 6, "success": 0.74, "missing": []}
    assert describe(done) == "top-5 0.74"


def test_an_incomplete_finished_run_says_it_is_not_scored():
    lost = {"state": "done", "evals": 5, "expected": 6, "success": 0.5, "missing": [0]}
    assert "INCOMPLETE: no evaluation of epochs 0; not scored" in describe(lost)
    assert describe({"state": "failed", "error": "boom"}) == "boom"
