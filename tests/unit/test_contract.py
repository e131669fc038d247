"""The plugin contract is checked when an entry point loads: a hand-written policy that meets
it gets the defaulted members and trains; a class that is not a policy, or lacks a member, is
refused in one line before any demo is made; a broken plugin blocks only its own name."""

from __future__ import annotations

import pytest
import torch

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.files import read_json
from mp1bench.interface import Shapes
from mp1bench.profiles import resolve

POL, SUITES = registry.POLICY_GROUP, registry.TASK_GROUP
SHAPES = Shapes(num_points=16, agent_pos_dim=2, action_dim=2)


@pytest.fixture
def plugins(plugin_entry_points):
    plugin_entry_points(POL, "hand_mlp", "mp1bench_fake.hand:HandMLP")
    plugin_entry_points(POL, "not_a_policy", "mp1bench_fake.hand:NotAPolicy")
    plugin_entry_points(POL, "no_predict", "mp1bench_fake.hand:NoPredict")
    plugin_entry_points(SUITES, "fake", "mp1bench_fake:SUITE")
    return plugin_entry_points


def test_a_hand_written_policy_gets_the_defaulted_members(plugins):
    cls = registry.get_policy_class("hand_mlp")
    assert cls is registry.get_policy_class("hand_mlp")  # one class, loaded once
    assert cls.__name__ == "HandMLP" and cls.version == 1 and dict(cls.train_defaults) == {}
    torch.manual_seed(0)
    policy = cls(cls.config_class(), SHAPES)
    assert policy.network is policy.net and policy.shapes == SHAPES and policy.nfe == 1
    obs = {"point_cloud": torch.randn(3, 2, 16, 3), "agent_pos": torch.randn(3, 2, 2)}
    gens = [torch.Generator().manual_seed(i) for i in range(3)]
    torch.testing.assert_close(policy.act(obs, gens), policy.predict_action(obs))
    assert policy.act(obs, gens).shape == (3, 3, 2)


@pytest.mark.parametrize(
    ("name", "missing"),
    [
        ("not_a_policy", "not a torch.nn.Module subclass"),
        ("no_predict", "a `predict_action` method"),
    ],
)
def test_a_non_conforming_policy_is_refused_in_one_line(plugins, name, missing):
    with pytest.raises(UserError) as err:
        registry.get_policy_class(name)
    text = str(err.value)
    assert "\n" not in text and f"'{name}'" in text and "mp1bench_fake.hand:" in text
    assert missing in text and "contract" in text


def test_a_broken_policy_plugin_blocks_only_its_own_name(plugins):
    spec = resolve("mp1", "door-open", 0, "cpu")[0]
    assert spec.method == "mp1"
    assert main(["config", "dp3", "--profile", "cpu"]) == 0
    with pytest.raises(UserError, match="no_predict"):
        resolve("no_predict", "fake-reach", 0, "smoke")


def test_a_non_conforming_suite_is_refused_and_never_blocks_the_others(plugin_entry_points):
    plugin_entry_points(SUITES, "nosuite", "mp1bench_fake.hand:NotAPolicy")
    with pytest.raises(UserError, match="'nosuite'.*needs a `name` string; a `task_names`"):
        registry.get_suite("nosuite")
    assert "nosuite" not in registry.all_suites() and "metaworld" in registry.all_suites()


def test_the_refusal_comes_before_any_demo_or_step(plugins, tmp_path, capsys, fake_profile):
    prof = fake_profile()
    results, data = tmp_path / "results", tmp_path / "data"
    args = ["--profile", str(prof), "--results", str(results), "--data", str(data)]
    assert main(["train", "no_predict", "fake-reach", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "predict_action" in err[0]
    assert not data.exists() and not results.exists()
    # the conforming hand-written policy trains and is evaluated at every due epoch
    assert main(["train", "hand_mlp", "fake-reach", *args]) == 0
    (summary,) = results.glob("records/*/summary.json")
    assert read_json(summary)["eval_epochs"] == [0, 1, 2]
    # stderr is no terminal here: one plain line per evaluation, no progress bar
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("hand_mlp fake-reach s0: epoch")]
    assert len(lines) == 3 and "epoch 2/2" in lines[-1]
    assert "\r" not in err and "it/s" not in err and "ep/s" not in err
