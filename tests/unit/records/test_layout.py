"""Where a run's files live: records apart from weights; a root that holds no records says so."""

import json

from mp1bench.records.layout import RunDir, no_records_note


def test_run_dir_keeps_records_apart_from_weights(tmp_path):
    run = RunDir.of("abc123", tmp_path)
    assert run.path == tmp_path / "records" / "abc123"
    assert run.weights == tmp_path / "runs" / "abc123"
    assert run.final.parent == run.weights and run.ckpt.parent == run.weights
    for p in (run.summary, run.evals, run.train_log, run.error, run.spec):
        assert p.parent == run.path
    assert not run.done
    run.path.mkdir(parents=True)
    run.summary.write_text(json.dumps({"run_id": "abc123"}))
    assert run.done


def test_a_root_without_records_is_named_in_one_line(tmp_path):
    note = no_records_note(tmp_path)
    assert note is not None and str(tmp_path.resolve()) in note and "\n" not in note
    (tmp_path / "records").mkdir()
    assert no_records_note(tmp_path) is None
