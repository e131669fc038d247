"""The parsing the commands share: lists both ways, seeds and counts in range, usage errors as
one-line UserErrors, the profile names read from the folder."""

import pytest

from mp1bench.cli.common import Parser, at_least_one, profile_names, seed, split
from mp1bench.errors import UserError


def test_lists_are_accepted_with_spaces_or_commas():
    assert split(["mp1", "dp3,flowpolicy"]) == ["mp1", "dp3", "flowpolicy"]
    assert split("0,1") == ["0", "1"] and split(None) == []


def test_seeds_are_integers_in_numpys_range():
    assert seed("7") == 7 and seed(2**32 - 1) == 2**32 - 1
    for bad, words in [("abc", "not an integer"), ("-1", "must lie in"), (2**32, "must lie in")]:
        with pytest.raises(UserError, match=words):
            seed(bad)


def test_counts_are_at_least_one():
    assert at_least_one("3") == 3
    for bad in ("0", "-2", "two"):
        with pytest.raises(UserError):
            at_least_one(bad)


def test_a_usage_error_is_a_user_error_naming_the_command():
    parser = Parser(prog="mp1bench demo")
    parser.add_argument("--n", type=int)
    with pytest.raises(UserError, match="^mp1bench demo: .*--n"):
        parser.parse_args(["--n", "x"])


def test_profile_names_are_the_built_in_profiles():
    names = profile_names().split(" | ")
    assert {"cpu", "paper", "released", "smoke"} <= set(names) and names == sorted(names)
