"""Run profiles (smoke, cpu, paper) as data: a profile only changes numbers, never code."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mp1bench import registry
from mp1bench.config import (
    TRAIN_VERSION,
    RunSpec,
    TrainConfig,
    apply_overrides,
    check_keys,
    did_you_mean,
    load_named_toml,
    make_spec,
    parse_overrides,
    settings_of,
)
from mp1bench.errors import UserError

HERE = Path(__file__).parent


@dataclass(frozen=True)
class Profile:
    """A named set of train and policy settings, with the ways it deviates from the paper's text.

    `reduced` says whether its numbers are at a smaller scale than the paper's (smoke, cpu);
    `released` deviates from the text but not in scale: it is the recipe that produced them."""

    name: str  # the built-in name, or the absolute path of a profile file
    description: str
    deviations: tuple[str, ...]
    train: dict[str, Any] = field(default_factory=dict)
    policy: dict[str, dict[str, Any]] = field(default_factory=dict)  # "all" or a method name
    suite: dict[str, dict[str, Any]] = field(default_factory=dict)  # suite -> {"train": {...}}

    reduced: bool = True  # a smaller scale than the paper's, whose numbers are not comparable
    scratch: bool = False  # throwaway runs (smoke): their records are kept where git ignores them
    compare_with: str = ""  # a profile of another budget its reports set beside (cpu-long: cpu)

    @property
    def full_scale(self) -> bool:
        """Return True for a profile at the paper's scale (paper, released): it trains on a
        GPU (one per run on Slurm by default; on a CPU only when device=cpu is given)."""
        return not self.reduced

    @property
    def is_paper(self) -> bool:
        """Return True for the paper's own protocol (no deviations from its text)."""
        return not self.deviations


def load_profile(name: str) -> Profile:
    """Return the built-in profile `name`, or the profile in the TOML file at path `name`.

    Raises UserError for an unknown name or an unreadable file.
    """
    path, data = load_named_toml("profile", name, HERE)
    check_profile(path.stem, data)
    return Profile(
        name=path.stem if path.parent == HERE else str(path.resolve()),
        description=data.get("description", ""),
        deviations=tuple(data.get("deviations", ())),
        train=data.get("train", {}),
        policy=data.get("policy", {}),
        suite=data.get("suite", {}),
        reduced=bool(data.get("reduced", bool(data.get("deviations")))),
        scratch=bool(data.get("scratch", False)),
        compare_with=str(data.get("compare_with", "")),
    )


PROFILE_KEYS = (
    "description", "deviations", "reduced", "scratch", "compare_with", "train", "policy", "suite",
)  # fmt: skip


def check_profile(name: str, data: dict[str, Any]) -> None:
    """Raise UserError for a key of a profile file that nothing reads: an unknown section,
    an unknown train setting, a [policy.<method>] of no installed policy or with a key that
    policy does not have, a [policy.all] key that no installed policy has, an unknown suite."""
    check_keys(f"section in profile {name}", data, PROFILE_KEYS)
    train_keys = {f.name for f in dataclasses.fields(TrainConfig)}
    for section in ("train", "policy", "suite"):
        if not isinstance(data.get(section, {}), dict):
            raise UserError(f"profile {name}: [{section}] must be a table")
    check_keys(f"train setting in profile {name} [train]", data.get("train", {}), train_keys)
    named = set(data.get("policy", {})) - {"all"}
    classes = registry.loadable_policies(must=named)  # a broken plugin it never names is skipped
    methods = list(classes)
    fields = {m: {f.name for f in dataclasses.fields(c.config_class)} for m, c in classes.items()}
    policy = data.get("policy", {})
    check_keys(f"[policy.<method>] in profile {name}", policy, ["all", *methods])
    check_keys(
        f"key in profile {name} [policy.all]", policy.get("all", {}), set().union(*fields.values())
    )
    for method in methods:
        check_keys(f"{method} setting in profile {name}", policy.get(method, {}), fields[method])
    suites = data.get("suite", {})
    check_keys(f"suite in profile {name} [suite.<suite>]", suites, registry.TASK_SUITES.names())
    for suite, section in suites.items():
        check_keys(f"section in profile {name} [suite.{suite}]", section, ["train"])
        where = f"train setting in profile {name} [suite.{suite}.train]"
        check_keys(where, section.get("train", {}), train_keys)


def _scope_of(key: str, train_keys: set[str], policy_cls: type) -> tuple[str, str]:
    """Return ("train" | "policy", bare key) of override key `train.k`, `policy.k` or bare
    `k` (a bare key goes where it is a field). Raises UserError for a key in neither."""
    policy_keys = {f.name for f in dataclasses.fields(policy_cls.config_class)}
    scope, _, bare = key.partition(".")
    if scope == "train" and bare:
        if bare not in train_keys:
            raise UserError(did_you_mean("train setting", bare, train_keys))
        return "train", bare
    if scope == "policy" and bare:
        if bare not in policy_keys:
            raise UserError(did_you_mean(f"{policy_cls.name} setting", bare, policy_keys))
        return "policy", bare
    if key in train_keys:
        return "train", key
    if key in policy_keys:
        return "policy", key
    kind = f"key (neither a train nor a {policy_cls.name} setting)"
    raise UserError(did_you_mean(kind, key, train_keys | policy_keys))


def split_overrides(items: list[str], policy_cls: type) -> tuple[list[str], list[str]]:
    """Return (train, policy) overrides from `train.k=v`, `policy.k=v` or bare `k=v` items
    (a bare key goes where it is a field). Raises UserError for a key that is in neither."""
    train_keys = {f.name for f in dataclasses.fields(TrainConfig)}
    out: dict[str, list[str]] = {"train": [], "policy": []}
    for key, value in parse_overrides(items):
        scope, bare = _scope_of(key, train_keys, policy_cls)
        out[scope].append(f"{bare}={value}")
    return out["train"], out["policy"]


def split_values(values: Mapping[str, Any], policy_cls: type) -> tuple[dict, dict]:
    """Return (train, policy) settings {bare key: typed value} of `values` (keys as in
    `split_overrides`): an experiment file's values, handed on typed, never as strings."""
    train_keys = {f.name for f in dataclasses.fields(TrainConfig)}
    out: dict[str, dict[str, Any]] = {"train": {}, "policy": {}}
    for key, value in values.items():
        scope, bare = _scope_of(key, train_keys, policy_cls)
        out[scope][bare] = value
    return out["train"], out["policy"]


def split_inference_only(
    items: list[str], policy_cls: type, trained: bool = False
) -> tuple[list[str], list[str]]:
    """Return (training, runtime) items of `items`: a key whose field is marked INFERENCE_ONLY
    (device, inference_path, nfe, ddim_steps, ...) is a runtime setting, not part of the
    run's spec; for a `trained` run's re-evaluation so is one marked PACE_ONLY (num_threads).
    Raises UserError for an unknown key."""
    roles = ("inference_only", "pace_only") if trained else ("inference_only",)
    train_items, policy_items = split_overrides(items, policy_cls)
    spec, runtime = [], []
    for scope, scoped, config in (
        ("train", train_items, TrainConfig),
        ("policy", policy_items, policy_cls.config_class),
    ):
        free = set(settings_of(config, *roles))
        for item in scoped:  # the scope is kept: `policy.x` never becomes `train.x`
            (runtime if item.partition("=")[0] in free else spec).append(f"{scope}.{item}")
    return spec, runtime


def runtime_settings(policy_cls: type) -> list[str]:
    """Return the settings a trained run of `policy_cls` may be re-evaluated under."""
    return [
        *settings_of(policy_cls.config_class, "inference_only"),
        *settings_of(TrainConfig, "inference_only", "pace_only"),
    ]


def resolve(
    method: str,
    task: str,
    seed: int,
    profile: str,
    overrides: list[str] | Mapping[str, Any] | None = None,
) -> tuple[RunSpec, Any, TrainConfig, Profile]:
    """Return (spec, policy config, train config, profile) for one run.

    Precedence: config defaults < the method's `train_defaults` < profile < profile's suite
    section < `overrides` (`key=value` strings, or a mapping of typed values). The spec
    carries the method's, the suite's and the training code's versions and the task's
    settings (`TaskInfo.settings`).
    Raises UserError for an unknown method, task, profile, key or value.
    """
    cls = registry.get_policy_class(method)
    suite, info = registry.find_task(task)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise UserError(f"seed must be an integer >= 0, got {seed!r}")
    task = info.name  # an alias (a suite's short name) names the canonical task
    pcfg, train, prof = _profile_configs(method, suite.name, profile)
    if isinstance(overrides, Mapping):  # typed values (an experiment file's)
        train_items, policy_items = split_values(overrides, cls)
    else:  # `key=value` strings (a command line's)
        train_items, policy_items = split_overrides(list(overrides or []), cls)
    train = apply_overrides(train, train_items, what="train")
    pcfg = apply_overrides(pcfg, policy_items, what=f"policy {method}")
    versions = {
        "method": int(getattr(cls, "version", 1)),
        "suite": int(getattr(suite, "version", 1)),
        "train": TRAIN_VERSION,
    }
    spec = make_spec(method, task, seed, prof.name, pcfg, train, versions, info.settings())
    return spec, pcfg, train, prof


@functools.lru_cache(maxsize=256)
def _profile_configs(method: str, suite: str, profile: str) -> tuple[Any, TrainConfig, Profile]:
    """Return (policy config, train config, profile) of a method on a suite under a profile
    (frozen, so cached: a 400-run grid resolves in well under a second)."""
    cls = registry.get_policy_class(method)
    prof = load_profile(profile)
    method_train = apply_overrides(
        TrainConfig(), dict(getattr(cls, "train_defaults", {})), what=f"{method} train_defaults"
    )
    train_base = {**prof.train, **prof.suite.get(suite, {}).get("train", {})}
    train = apply_overrides(method_train, train_base, what=f"profile {prof.name} [train]")
    return policy_config(method, profile), train, prof


def policy_config(
    method: str, profile: str, overrides: Mapping[str, Mapping[str, Any]] | None = None
) -> Any:
    """Return the policy config of `method` under `profile`: its defaults, then the profile's
    [policy.all] (the keys the method has), then [policy.<method>], then `overrides` in the
    same form ({"all": {...}, method: {...}})."""
    cls = registry.get_policy_class(method)
    prof = load_profile(profile)
    fields = {f.name for f in dataclasses.fields(cls.config_class)}
    cfg = cls.config_class()
    overrides = overrides or {}
    for where, section, shared in (
        (f"profile {prof.name} [policy.all]", prof.policy.get("all", {}), True),
        (f"profile {prof.name} [policy.{method}]", prof.policy.get(method, {}), False),
        ("policy overrides ['all']", overrides.get("all", {}), True),
        (f"policy overrides [{method!r}]", overrides.get(method, {}), False),
    ):  # a shared section sets only the keys the method has
        items = {k: v for k, v in section.items() if not shared or k in fields}
        cfg = apply_overrides(cfg, items, what=where)
    return cfg


def configs_of(spec: RunSpec, runtime: list[str] | None = None) -> tuple[Any, TrainConfig]:
    """Return (policy config, train config) rebuilt from a stored spec alone (no profile file
    is read: a spec is self-contained); `runtime` holds runtime overrides (e.g. `device=cuda`,
    `nfe=2`, a profile's `eval_workers` as `runtime_items` gives them) that are not part of
    the spec."""
    cls = registry.get_policy_class(spec.method)
    train_rt, policy_rt = split_overrides(list(runtime or []), cls)
    pcfg = apply_overrides(cls.config_class(), dict(spec.policy), what=f"policy {spec.method}")
    tcfg = apply_overrides(TrainConfig(), dict(spec.train), what="train")
    return apply_overrides(pcfg, policy_rt), apply_overrides(tcfg, train_rt)


def runtime_items(train: TrainConfig) -> tuple[str, ...]:
    """Return the runtime (inference-only) train settings of a resolved config that differ
    from the defaults, as `train.k=v` items: where and how fast its run goes (a profile's
    `eval_workers`, `ckpt_every_min`). Not in the spec, they are resolved with it and handed
    to the run beside it (a grid's `Job.settings`)."""
    default = TrainConfig()
    return tuple(
        f"train.{k}={getattr(train, k)}"
        for k in settings_of(TrainConfig, "inference_only")
        if getattr(train, k) != getattr(default, k)
    )
