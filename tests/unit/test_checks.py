"""The one-line value checks: the closest known name (aliases from other codebases first), a
short listing when the known names are many, and ranges, choices and types named in the line."""

import pytest

from mp1bench.checks import (
    check_choice,
    check_keys,
    check_positive,
    check_range,
    check_type,
    did_you_mean,
)
from mp1bench.errors import UserError


def test_the_closest_name_is_offered_and_an_alias_beats_spelling():
    assert "Did you mean 'epochs'?" in did_you_mean("key", "epoch", ["epochs", "lr"])
    assert "Did you mean 'lr'?" in did_you_mean("key", "learning_rate", ["lr", "learning"])
    assert "Did you mean" not in did_you_mean("key", "zzz", ["epochs", "lr"])
    many = [f"key_{i}" for i in range(20)]
    line = did_you_mean("key", "key_1x", many)
    assert "20 names" in line and "key_19" not in line  # the one name, not the whole list


def test_checks_fail_in_one_line_naming_the_setting():
    with pytest.raises(UserError, match=r"unknown key 'lrr'.*Did you mean 'lr'"):
        check_keys("key", {"lr": 1, "lrr": 2}, ["lr", "epochs"])
    with pytest.raises(UserError, match=r"train.lr=-1 must be > 0"):
        check_positive("train", "lr", -1)
    check_positive("train", "warmup_steps", 0, strict=False)
    with pytest.raises(UserError, match=r"must lie in \[0.0, 1.0\)"):
        check_range("train", "ema_max", 1.0, 0.0, 1.0, open_hi=True)
    with pytest.raises(UserError, match="is not one of fp32, tf32"):
        check_choice("train", "precision", "fp16", ["fp32", "tf32"])
    with pytest.raises(UserError, match="must be an integer, got True"):
        check_type("seed", True, int, "an integer")  # a bool is not an int here
