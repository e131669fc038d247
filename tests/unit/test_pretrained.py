"""A finished run's policy loads from its final weights alone: with its demos deleted it
predicts actions and re-evaluates to exactly the run's own final evaluation."""

from __future__ import annotations

import shutil

import pytest
import torch

import mp1bench
from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.pretrained import evaluate_weights
from mp1bench.profiles import resolve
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
    final = RunDir.of(spec.run_id, root).read_evals()[-1]
    assert final["epoch"] == 3
    again = evaluate_weights(spec.run_id, results=root)
    for key in ("success", "success_step", "seeds", "steps", "success_rate", "mean_reward"):
        assert again[key] == final[key], key
    assert main(["eval", spec.run_id, "--results", str(root), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert f"run {spec.run_id}: success" in out and "over 2 episodes" in out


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
    assert data["schema"] == 1 and data["shapes"]["action_dim"] == 2
    old = tmp_path / "old.pt"
    torch.save({"ema": data["ema"], "spec": data["spec"]}, old)  # what a schema-0 run wrote
    obs = {"point_cloud": torch.randn(2, 2, 16, 3), "agent_pos": torch.randn(2, 2, 2)}
    torch.testing.assert_close(
        mp1bench.load_policy(old).predict_action(obs),
        mp1bench.load_policy(RunDir.of(spec.run_id, root).final).predict_action(obs),
    )
