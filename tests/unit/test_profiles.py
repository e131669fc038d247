"""Profiles as data: loading and checking a profile file, splitting overrides into train,
policy and inference-only settings, the precedence of `resolve`, and the profile's
runtime settings resolved beside the spec (a stored spec rebuilds with no profile file)."""

import dataclasses

import pytest

from mp1bench import registry
from mp1bench.errors import UserError
from mp1bench.grid import expand
from mp1bench.profiles import (
    check_profile,
    configs_of,
    load_profile,
    resolve,
    runtime_items,
    split_inference_only,
    split_overrides,
)

MP1 = registry.get_policy_class("mp1")


def test_builtin_profiles_say_their_scale():
    cpu, paper, released = (load_profile(n) for n in ("cpu", "paper", "released"))
    assert cpu.reduced and not cpu.full_scale and not cpu.is_paper
    assert paper.full_scale and paper.is_paper
    assert released.full_scale and not released.is_paper  # deviates in recipe, not in scale
    assert load_profile("smoke").scratch and not cpu.scratch
    with pytest.raises(UserError, match="Did you mean 'cpu'"):
        load_profile("cpuu")


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"trian": {}}, "section in profile p"),
        ({"train": {"epoch": 3}}, "train setting in profile p"),
        ({"train": []}, r"\[train\] must be a table"),
        ({"policy": {"mp2": {}}}, r"\[policy.<method>\] in profile p"),
        ({"policy": {"all": {"no_such_key": 1}}}, r"key in profile p \[policy.all\]"),
        ({"policy": {"mp1": {"ddim_steps": 5}}}, "mp1 setting in profile p"),
        ({"suite": {"metaworl": {}}}, r"suite in profile p \[suite.<suite>\]"),
        ({"suite": {"metaworld": {"train": {"lrr": 1}}}}, r"\[suite.metaworld.train\]"),
    ],
)
def test_a_key_nothing_reads_is_refused(data, match):
    with pytest.raises(UserError, match=match):
        check_profile("p", data)


def test_overrides_go_where_their_key_is_a_field():
    assert split_overrides(["lr=1e-3", "dispersive=false"], MP1) == (
        ["lr=1e-3"],
        ["dispersive=false"],
    )
    assert split_overrides(["policy.nfe=2", "train.epochs=3"], MP1) == (["epochs=3"], ["nfe=2"])
    with pytest.raises(UserError, match="neither a train nor a mp1 setting"):
        split_overrides(["ddim_steps=5"], MP1)  # DP3's, not MP1's
    with pytest.raises(UserError, match="train setting"):
        split_overrides(["train.dispersive=false"], MP1)


def test_inference_only_settings_are_split_from_the_spec():
    spec, runtime = split_inference_only(
        ["nfe=2", "lr=1e-3", "device=cpu", "dispersive=false", "eval_workers=2"], MP1
    )
    assert spec == ["train.lr=1e-3", "policy.dispersive=false"]
    assert runtime == ["train.device=cpu", "train.eval_workers=2", "policy.nfe=2"]


def test_resolve_applies_method_then_profile_then_suite_then_overrides():
    spec, pcfg, train, prof = resolve("mp1", "door-open", 0, "cpu")
    assert prof.name == "cpu" and train.epochs == 15 and train.pad_after == 3  # method default
    assert resolve("mp1", "adroit-door", 0, "paper")[2].epochs == 3000  # [suite.adroit.train]
    spec2, _, train2, _ = resolve("mp1", "door-open", 0, "cpu", ["epochs=4", "pad_after=1"])
    assert (train2.epochs, train2.pad_after) == (4, 1) and spec2.run_id != spec.run_id
    with pytest.raises(UserError, match="seed must be an integer >= 0"):
        resolve("mp1", "door-open", -1, "cpu")


def test_a_profiles_runtime_settings_travel_with_the_spec_not_in_it():
    """paper's eval_workers and ckpt_every_min are resolved with the spec (runtime_items, a
    grid job's settings), and a stored spec rebuilds its configs with no profile file."""
    spec, _, train, _ = resolve("mp1", "door-open", 0, "paper")
    assert runtime_items(train) == ("train.ckpt_every_min=30.0", "train.eval_workers=4")
    assert runtime_items(resolve("mp1", "door-open", 0, "cpu")[2]) == ()
    job = next(j for j in expand("table1", profile="paper").jobs if j.spec == spec)
    assert job.settings == runtime_items(train)
    gone = dataclasses.replace(spec, profile="/no/such/profile.toml")
    pcfg, tcfg = configs_of(gone, [*job.settings, "nfe=2", "eval_workers=1"])
    assert pcfg.nfe == 2 and tcfg.ckpt_every_min == 30 and tcfg.eval_workers == 1
    assert configs_of(gone)[1].eval_workers == 1  # the spec alone: the defaults
