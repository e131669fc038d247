"""Policies and task suites are found through entry points; unknown names fail helpfully."""

import pytest

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.policies.mp1 import MP1Policy


def test_builtin_policy_registered_through_entry_point():
    assert "mp1" in registry.POLICIES.names()
    assert registry.get_policy_class("mp1") is MP1Policy


def test_unknown_name_lists_known_and_suggests():
    with pytest.raises(UserError, match="Did you mean 'mp1'.*Known: .*mp1"):
        registry.get_policy_class("mp11")


def test_list_policies(capsys):
    assert main(["list", "policies"]) == 0
    assert "mp1" in capsys.readouterr().out
