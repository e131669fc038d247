"""The plugin contract, checked when an entry point is loaded: a policy class or a task suite
that does not conform is refused in one line (naming the plugin, its package and what is
missing) before any demo is made or any step trained.

A policy plugin may subclass `mp1bench.interface.Policy` or implement the interface by hand (an
`nn.Module` with `name`, `config_class`, `__init__(config, shapes)`, `set_normalizer`,
`compute_loss`, `predict_action` and `nfe`); a hand-written one is given the members that have
a default (`act`, `network`, `version`, `train_defaults`, `diagnostics`) through
`with_defaults`, its own definitions always winning.
"""

from __future__ import annotations

import dataclasses
import inspect
from importlib import metadata
from typing import Any

from torch import nn

from mp1bench.errors import UserError
from mp1bench.interface import Policy, PolicyDefaults

POLICY_METHODS = ("set_normalizer", "compute_loss", "predict_action")
SUITE_METHODS = ("task_names", "task_info", "make_env", "expert")


def plugin_label(ep: metadata.EntryPoint) -> str:
    """Return "'name' (module:object, package dist-name)" for an entry point."""
    dist = getattr(ep, "dist", None)
    package = f", package {dist.name}" if dist is not None and dist.name else ""
    return f"{ep.name!r} ({ep.value}{package})"


def policy_problems(obj: Any) -> list[str]:
    """Return what `obj` lacks to be a policy class (empty: it conforms)."""
    if not inspect.isclass(obj):
        return [f"it is a {type(obj).__name__}, not a class"]
    if not issubclass(obj, nn.Module):
        return ["it is not a torch.nn.Module subclass"]
    problems = []
    if not isinstance(getattr(obj, "name", None), str) or not obj.name:
        problems.append("a `name` string")
    config = getattr(obj, "config_class", None)
    if not (inspect.isclass(config) and dataclasses.is_dataclass(config)):
        problems.append("a `config_class` dataclass")
    for member in POLICY_METHODS:
        if not callable(getattr(obj, member, None)):
            problems.append(f"a `{member}` method")
    if not hasattr(obj, "nfe"):
        problems.append("an `nfe` property")
    abstract = sorted(getattr(obj, "__abstractmethods__", ()))
    if abstract:
        problems.append(f"definitions of its abstract {', '.join(abstract)}")
    try:
        inspect.signature(obj).bind(None, None)
    except TypeError:
        problems.append("an `__init__(config, shapes)`")
    except ValueError:  # no signature to read (a C type): leave it to the call
        pass
    return problems


def suite_problems(obj: Any) -> list[str]:
    """Return what `obj` lacks to be a task suite (empty: it conforms)."""
    problems = []
    if not isinstance(getattr(obj, "name", None), str) or not obj.name:
        problems.append("a `name` string")
    problems += [f"a `{m}` method" for m in SUITE_METHODS if not callable(getattr(obj, m, None))]
    return problems


def with_defaults(cls: type) -> type:
    """Return `cls` if it subclasses Policy, else a subclass of it that adds Policy's
    defaulted members it does not define (same name, module and qualified name)."""
    if issubclass(cls, Policy):
        return cls

    def __init__(self: Any, config: Any, shapes: Any) -> None:
        cls.__init__(self, config, shapes)
        for key, value in (("config", config), ("shapes", shapes)):
            if key not in vars(self):  # variants rebuild a policy from these
                setattr(self, key, value)

    return type(
        cls.__name__,
        (cls, PolicyDefaults),
        {
            "__init__": __init__,
            "__module__": cls.__module__,
            "__qualname__": cls.__qualname__,
            "__doc__": cls.__doc__,
        },
    )


def check_policy(ep: metadata.EntryPoint, obj: Any) -> type:
    """Return the policy class loaded from `ep` (with its defaults) or raise UserError."""
    problems = policy_problems(obj)
    if problems:
        what = problems[0] if problems[0].startswith("it is") else f"it needs {'; '.join(problems)}"
        raise UserError(
            f"policy plugin {plugin_label(ep)} does not meet the policy contract: {what} "
            "(see baselines/README.md, or subclass mp1bench.interface.Policy)"
        )
    return with_defaults(obj)


def check_suite(ep: metadata.EntryPoint, obj: Any) -> Any:
    """Return the task suite loaded from `ep` or raise UserError naming what it lacks."""
    problems = suite_problems(obj)
    if problems:
        raise UserError(
            f"task suite plugin {plugin_label(ep)} does not meet the suite contract: it needs "
            f"{'; '.join(problems)} (see examples/plugin_suite/README.md)"
        )
    return obj
