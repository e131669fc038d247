"""A finished run's policy loads from its final weights alone: with its demos deleted it
predicts actions and re-evaluates to exactly the run's own final evaluation."""

from __future__ import annotations

import dataclasses
import re
import shutil

import pytest
import torch

import mp1bench
from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.pretrained import evaluate_weights, reevaluate
from mp1bench.profiles import resolve
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.train import Trainer


@pytest.fixture
def finished(plugin_entry_points, tmp_path, fake_profile):
    plugin_entry_points("mp1bench.policies", "hand_mlp", "mp1bench_fake.hand:HandMLP")
    plugin_entry_points("mp1bench.tasks", "fake", "mp1bench_fake:SUITE")
    prof = fake_profile(epochs=3, eval_every=3, eval_episodes=4, eval_batch=2)
    spec = resolve("hand_mlp", "fake-reach", 0, str(prof))[0]
    root, data = tmp_path / "results", tmp_path / "data"
    Trainer(spec, root, data, progress=False)()
    shutil.rmtree(data)  # no demos at hand from here on
    return spec, root


def test_load_policy_predicts_without_demos(finished):
    spec, root = finished
    policy = mp1bench.load_policy(RunDir.of(spec.run_id, root).final)
    assert policy.run_spec == spec and not policy.training
    obs = {"point_cloud": torch.randn(5, 2, 16, 3), "agent_pos": torch.randn(5, 2, 2)}
    assert policy.predict_action(obs).shape == (5, 3, 2)


def test_eval_reproduces_the_runs_final_evaluation_exactly(finished, capsys):
    spec, root = finished
    final = RunRecords.of(spec.run_id, root).evaluations()[-1].record()
    assert final["epoch"] == 3
    again = evaluate_weights(spec.run_id, results=root)
    for key in ("success", "success_step", "seeds", "steps", "success_rate", "mean_reward"):
        assert again[key] == final[key], key
    assert main(["eval", spec.run_id, "--results", str(root), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert f"run {spec.run_id}: success" in out and "over 2 episodes" in out


def test_a_variant_is_recorded_from_the_weights_alone(finished, monkeypatch):
    """reevaluate reads no demos (the fixture removed them, and making them fails here): the
    variant under the run's own settings repeats its final evaluation, recorded once."""
    from mp1bench.data import demos
    from mp1bench.train import trainer

    spec, root = finished
    for module in (demos, trainer):  # the trainer's way to a policy would make the demos
        monkeypatch.setattr(module, "generate_demos", lambda *a, **k: pytest.fail("demos read"))
    records = RunRecords.of(spec.run_id, root)
    rec = reevaluate(spec, "again", ["train.num_threads=1"], root)
    final = records.evaluations()[-1]
    assert rec["success"] == list(final.success) and rec["seeds"] == list(final.seeds)
    assert rec["name"] == "again" and rec["epoch"] == final.epoch
    assert reevaluate(spec, "again", [], root) == records.variant("again").record()
    with pytest.raises(UserError, match="has not finished"):
        reevaluate(dataclasses.replace(spec, seed=5), "again", [], root)


def test_eval_refuses_a_training_setting_and_missing_weights(finished, tmp_path):
    spec, root = finished
    with pytest.raises(UserError, match="'train.lr=1' changes training"):
        evaluate_weights(spec.run_id, ["lr=1"], results=root)
    assert main(["eval", "0123456789ab", "--results", str(root)]) == 2
    bad = tmp_path / "bad.pt"
    torch.save({"x": 1}, bad)
    with pytest.raises(UserError, match="not a run's final weights"):
        mp1bench.load_policy(bad)


def test_weights_written_before_schema_1_load_from_their_spec(finished, tmp_path):
    spec, root = finished
    data = torch.load(RunDir.of(spec.run_id, root).final, weights_only=True)
    assert data["schema"] == 2 and data["shapes"]["action_dim"] == 2
    assert data["run_id"] == spec.run_id and data["method_version"] == 1
    old = tmp_path / "old.pt"
    torch.save({"ema": data["ema"], "spec": data["spec"]}, old)  # what a schema-0 run wrote
    obs = {"point_cloud": torch.randn(2, 2, 16, 3), "agent_pos": torch.randn(2, 2, 2)}
    torch.testing.assert_close(
        mp1bench.load_policy(old).predict_action(obs),
        mp1bench.load_policy(RunDir.of(spec.run_id, root).final).predict_action(obs),
    )


def test_another_runs_weights_are_refused_by_every_reader(finished, tmp_path, capsys):
    """Seed 1's final.pt copied into seed 0's weights folder: eval, load_policy (by run id or
    folder), evaluate_weights and reevaluate refuse it in one line; written before schema 2 (no
    run_id), it is refused by its spec's hash, and seed 0's own old weights still load."""
    spec, root = finished
    other = dataclasses.replace(spec, seed=1)
    Trainer(other, root, tmp_path / "data", progress=False)()
    mine, theirs = RunDir.of(spec.run_id, root), RunDir.of(other.run_id, root)
    own = torch.load(mine.final, weights_only=True)
    shutil.copy(theirs.final, mine.final)
    said = f"holds run {other.run_id}'s weights (method hand_mlp, task fake-reach, seed 1)"
    message = re.escape(said)
    assert main(["eval", spec.run_id, "--results", str(root)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err and f"not run {spec.run_id}'s" in err, err
    with pytest.raises(UserError, match=message):
        evaluate_weights(spec.run_id, results=root)
    for where in (mine.weights, mine.final):
        with pytest.raises(UserError, match=message):
            mp1bench.load_policy(where)
    with pytest.raises(UserError, match=message):
        evaluate_weights(spec.run_id, ["train.num_threads=1"], results=root)
    with pytest.raises(UserError, match=message):
        reevaluate(spec, "again", [], root)
    assert not mine.extra_evals.exists()  # nothing recorded as seed 0's
    old = torch.load(theirs.final, weights_only=True)
    torch.save({k: old[k] for k in ("ema", "spec")}, mine.final)  # schema 0: no run_id
    with pytest.raises(UserError, match=message):
        mp1bench.load_policy(mine.weights)
    torch.save({k: own[k] for k in ("ema", "spec")}, mine.final)
    assert mp1bench.load_policy(mine.weights).run_spec == spec
    loose = tmp_path / "elsewhere.pt"  # a file outside any run folder: no owner to check
    shutil.copy(theirs.final, loose)
    assert mp1bench.load_policy(loose).run_spec == other
