"""Lazy discovery of policies and task suites from the `mp1bench.policies` and `mp1bench.tasks`
entry-point groups; built-in plugins register exactly as a third-party package would."""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from mp1bench.config import did_you_mean
from mp1bench.errors import UserError

log = logging.getLogger(__name__)

_WARNED: set[tuple[str, str, str]] = set()  # (group, name, target) of plugins warned about
POLICY_GROUP = "mp1bench.policies"
TASK_GROUP = "mp1bench.tasks"


@dataclass(frozen=True)
class Registry:
    """Names of one entry-point group, each mapped to a "module:object" target imported on use."""

    group: str
    kind: str
    contract: str = ""  # the mp1bench.contract function that checks what an entry loads

    def entry_points(self) -> tuple[metadata.EntryPoint, ...]:
        """Return the installed entry points of the group (read once per process)."""
        return _entry_points(self.group)

    def targets(self) -> dict[str, str]:
        """Return {name: "module:object"} for every installed entry point of the group."""
        return {ep.name: ep.value for ep in self.entry_points()}

    def names(self) -> list[str]:
        """Return the sorted known names."""
        return sorted(self.targets())

    def load(self, name: str) -> Any:
        """Import and return the object registered as `name`.

        Raises UserError (listing the known names and the closest one) for an unknown name, for
        a registered target that fails to import, and for one that breaks the plugin contract
        (mp1bench.contract: checked here, before anything uses it).
        """
        if name not in self.targets():
            refresh()  # a plugin may have been installed since the entry points were read
        for ep in self.entry_points():
            if ep.name == name:
                try:
                    return _load(ep, self.contract)
                except UserError:
                    raise
                except Exception as exc:  # a broken plugin is the user's environment to fix
                    raise UserError(
                        f"{self.kind} {name!r} ({ep.value}) failed to import: "
                        f"{type(exc).__name__}: {exc}"
                    ) from exc
        raise UserError(did_you_mean(self.kind, name, self.names()))


def refresh() -> None:
    """Forget the entry points read so far (they are read again on next use)."""
    _entry_points.cache_clear()
    metadata_cache = getattr(metadata, "_cache_clear", None)
    if callable(metadata_cache):
        metadata_cache()


def _warn_once(registry: Registry, name: str, message: str) -> None:
    """Log `message` about plugin `name` of `registry` once per process (a report asks for
    the suites many times; a broken plugin is said once)."""
    key = (registry.group, name, registry.targets().get(name, ""))
    if key not in _WARNED:
        _WARNED.add(key)
        log.warning("%s", message)


@functools.cache
def _entry_points(group: str) -> tuple[metadata.EntryPoint, ...]:
    return tuple(metadata.entry_points(group=group))


@functools.cache
def _load(ep: metadata.EntryPoint, contract: str = "") -> Any:
    obj = ep.load()
    if not contract:
        return obj
    from mp1bench import contract as checks  # imports torch: only once a plugin is used

    return getattr(checks, contract)(ep, obj)


POLICIES = Registry(POLICY_GROUP, "policy", "check_policy")
TASK_SUITES = Registry(TASK_GROUP, "task suite", "check_suite")


def get_policy_class(name: str) -> type:
    """Return the Policy class registered under `name` (raises UserError if unknown)."""
    return POLICIES.load(name)


def loadable_policies(must: set[str] | frozenset[str] = frozenset()) -> dict[str, type]:
    """Return {name: class} of every installed policy that loads and meets the contract; one
    that does not is left out with a warning (so that it blocks only its own name), unless
    it is in `must`, for which the UserError is raised."""
    out = {}
    for name in POLICIES.names():
        try:
            out[name] = POLICIES.load(name)
        except UserError as exc:
            if name in must:
                raise
            _warn_once(POLICIES, name, f"{exc}; it is unavailable")
    return out


def get_suite(name: str) -> Any:
    """Return the TaskSuite registered under `name` (raises UserError if unknown)."""
    return TASK_SUITES.load(name)


def all_suites() -> dict[str, Any]:
    """Return every installed task suite that imports, by name. A suite whose package fails to
    import (a broken or half-uninstalled plugin) is left out with a warning, so that it never
    blocks the tasks of the others; `get_suite(name)` still raises for it."""
    out = {}
    for name in TASK_SUITES.names():
        try:
            out[name] = TASK_SUITES.load(name)
        except UserError as exc:
            _warn_once(TASK_SUITES, name, f"{exc}; its tasks are unavailable")
    return out


def find_task(task: str) -> tuple[Any, Any]:
    """Return (suite, catalogue row) of the task named `task` in any installed suite.

    A suite may map short names to its tasks in an optional `aliases` dict; an alias resolves
    to the canonical row (its `name` is the canonical task name), unless some suite has a task
    of that name. Raises UserError naming the closest known task when no suite has it.
    """
    for attempt in range(2):
        known: list[str] = []
        suites = list(all_suites().values())
        for suite in suites:
            names = suite.task_names()
            if task in names:
                return suite, suite.task_info(task)
            known.extend(names)
        for suite in suites:  # a task name always wins over another suite's alias
            aliases = getattr(suite, "aliases", None) or {}
            if task in aliases:  # a short name the suite maps to one of its tasks
                return suite, suite.task_info(aliases[task])
        if attempt == 0:
            refresh()  # a task plugin may have been installed since
    message = did_you_mean("task", task, known).split(" Known: ")[0]
    raise UserError(f"{message} See `mp1bench list tasks` for the {len(known)} known tasks")
