"""Overrides are type-checked; errors are one line with exit status 2; run ids are stable."""

import dataclasses

import pytest

from mp1bench.cli import main
from mp1bench.config import TrainConfig, apply_overrides, make_spec
from mp1bench.errors import UserError
from mp1bench.policies.mp1 import MP1Config


def test_overrides_apply_and_keep_types():
    cfg = apply_overrides(
        MP1Config(), ["share_r_equals_t=0.25", "down_dims=[8,16]", "dispersive=false"]
    )
    assert cfg.share_r_equals_t == 0.25 and cfg.down_dims == (8, 16) and cfg.dispersive is False
    assert isinstance(cfg, MP1Config) and dataclasses.is_dataclass(cfg)


@pytest.mark.parametrize(
    "item",
    ["lrr=3", "cfg_scale=abc", "nfe=1.5", "cfg_form=foo", "share_r_equals_t=2", "noequals"],
)
def test_bad_overrides_raise_user_error(item):
    with pytest.raises(UserError):
        apply_overrides(MP1Config(), [item])


@pytest.mark.parametrize("item", ["lrr=3", "cfg_scale=abc"])
def test_cli_bad_override_is_one_line_exit_2(item, capsys):
    assert main(["config", "mp1", item]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mp1bench: error:")
    assert item.split("=")[0] in err


def test_cli_unknown_policy_suggests_closest(capsys):
    assert main(["config", "mp2"]) == 2
    assert "Did you mean 'mp1'?" in capsys.readouterr().err


def test_run_id_is_stable_and_ignores_inference_only_fields():
    a = make_spec("mp1", "reach", 0, "smoke", MP1Config(), TrainConfig())
    runtime = TrainConfig(device="cpu", inference_path="compile", logger="tensorboard")
    b = make_spec("mp1", "reach", 0, "smoke", MP1Config(nfe=4), runtime)
    c = make_spec("mp1", "reach", 0, "smoke", MP1Config(cfg_scale=1.0), TrainConfig())
    assert a.run_id == b.run_id and len(a.run_id) == 12
    assert a.run_id != c.run_id
    assert (
        a.canonical()
        == make_spec("mp1", "reach", 0, "smoke", MP1Config(), TrainConfig()).canonical()
    )


def test_train_config_validates():
    with pytest.raises(UserError):
        apply_overrides(TrainConfig(), ["n_action_steps=4"])
    with pytest.raises(UserError, match="inference_path"):
        apply_overrides(TrainConfig(), ["inference_path=turbo"])


def test_eval_epochs_list_is_honoured_and_in_the_run_id_only_when_set():
    from mp1bench.profiles import resolve
    from mp1bench.runner import expand
    from mp1bench.train import eval_epochs

    base = TrainConfig(epochs=20, eval_every=10)
    assert eval_epochs(base) == [0, 10, 20]
    listed = apply_overrides(base, ["eval_epochs=[0,2,5,11]"])
    assert eval_epochs(listed) == [0, 2, 5, 11, 20]  # eval_last adds the last epoch
    assert eval_epochs(apply_overrides(listed, ["eval_last=false"])) == [0, 2, 5, 11]
    # at its default the setting is not in the spec: the recorded runs keep their ids
    spec = resolve("mp1", "door-open", 0, "cpu")[0]
    assert "eval_epochs" not in spec.train
    moved = resolve("mp1", "door-open", 0, "cpu", ["eval_epochs=[0,3,15]"])[0]
    assert moved.train["eval_epochs"] == [0, 3, 15] and moved.run_id != spec.run_id
    # the scaling experiment's runs evaluate what its file lists
    job = expand("scaling", ["assembly"], ["mp1"], [0], "cpu").jobs[0]
    cfg = apply_overrides(TrainConfig(), dict(job.spec.train))
    assert len(eval_epochs(cfg)) >= 12 and cfg.epochs == 239
    assert sum(63 * (e + 1) <= 1008 for e in eval_epochs(cfg)) >= 4


@pytest.mark.parametrize(
    "items", [["eval_epochs=[5,3]"], ["eval_epochs=[0,99]"], ["eval_epochs=[-1]"]]
)
def test_eval_epochs_must_be_increasing_epochs_of_the_run(items):
    with pytest.raises(UserError, match="eval_epochs"):
        apply_overrides(TrainConfig(epochs=20), items)


def test_a_key_from_another_codebase_gets_its_name_here(capsys):
    assert main(["train", "mp1", "door-open", "learning_rate=1e-3"]) == 2
    err = capsys.readouterr().err
    assert "Did you mean 'lr'?" in err and len(err.strip().splitlines()) == 1
