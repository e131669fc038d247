"""Policies and task suites are found through entry points; unknown names fail helpfully."""

import pytest

from mp1bench import registry
from mp1bench.errors import UserError
from mp1bench.policies.mp1 import MP1Policy


def test_builtin_policy_registered_through_entry_point():
    assert "mp1" in registry.POLICIES.names()
    assert registry.get_policy_class("mp1") is MP1Policy


def test_unknown_name_lists_known_and_suggests():
    with pytest.raises(UserError, match="Did you mean 'mp1'.*Known: .*mp1"):
        registry.get_policy_class("mp11")


def test_a_broken_suite_plugin_never_blocks_the_others(monkeypatch, caplog):
    from importlib import metadata

    from mp1bench import registry

    broken = metadata.EntryPoint("broken", "no_such_module_xyz:SUITE", registry.TASK_GROUP)
    real = registry._entry_points(registry.TASK_GROUP)
    monkeypatch.setattr(
        registry, "_entry_points", lambda g: (*real, broken) if g == registry.TASK_GROUP else ()
    )
    suites = registry.all_suites()
    assert "broken" not in suites and "metaworld" in suites
    assert "no_such_module_xyz" in caplog.text
    assert registry.find_task("reach")[1].name == "reach"


def test_a_broken_plugin_warns_once_per_process(monkeypatch, caplog):
    """A report asks for the suites and policies many times: each broken plugin says so once."""
    from importlib import metadata

    monkeypatch.setattr(registry, "_WARNED", set())
    real = {g: registry._entry_points(g) for g in (registry.TASK_GROUP, registry.POLICY_GROUP)}
    broken = {
        registry.TASK_GROUP: metadata.EntryPoint("bad", "no_such_suite_abc:S", registry.TASK_GROUP),
        registry.POLICY_GROUP: metadata.EntryPoint(
            "bad", "no_such_policy_abc:P", registry.POLICY_GROUP
        ),
    }
    monkeypatch.setattr(registry, "_entry_points", lambda g: (*real.get(g, ()), broken[g]))
    for _ in range(13):
        registry.all_suites()
        registry.loadable_policies()
        registry.find_task("reach")
    said = [r.getMessage() for r in caplog.records]
    assert sum("no_such_suite_abc" in m for m in said) == 1
    assert sum("no_such_policy_abc" in m for m in said) == 1
    with pytest.raises(UserError, match="no_such_suite_abc"):  # asked for by name: still raised
        registry.get_suite("bad")
