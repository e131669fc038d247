"""Canonical JSON of configs and the run spec, whose hash is the run's id: what is part of
it (a field's metadata says; `settings_of` reads the one table) and what is not."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mp1bench.config.train import TrainConfig

TRAIN_VERSION = 3
"""Version of the shared training and evaluation code, part of every run id. History:
1: first landing; 2: the released EMA warm-up (decay 0 for updates 0 and 1, then 1 - k^-0.75),
the released normaliser on near-constant dimensions (shifted by the minimum); 3: evaluation
noise from a generator per episode seeded from its env seed (not the global torch RNG),
episodes stop at their success under the any rule; the evaluation envs of a batched evaluation
(eval_batch > 1) are seeded seed, seed + 2, ...; fused AdamW (fused_optimizer)."""


def to_dict(obj: Any) -> Any:
    """Return plain JSON-able data (dicts, lists, numbers, strings) for dataclasses and tuples."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_dict(v) for v in obj]
    return obj


def training_dict(obj: Any) -> Any:
    """Return `to_dict(obj)` without the fields marked INFERENCE_ONLY, nor those marked
    ID_IF_SET that hold their default (recursively)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: training_dict(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not f.metadata.get("inference_only") and not _unset(obj, f)
        }
    return to_dict(obj)


def _unset(obj: Any, f: dataclasses.Field) -> bool:
    """Return True for an ID_IF_SET field of `obj` that holds its default."""
    if not f.metadata.get("id_if_set"):
        return False
    default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return to_dict(getattr(obj, f.name)) == to_dict(default)


def settings_of(config: type, *roles: str) -> tuple[str, ...]:
    """Return the fields of dataclass `config` marked with any of `roles` ("inference_only",
    "pace_only", "id_if_set"): the one table of which settings are part of the run id (those
    not inference_only), which a trained run may be re-evaluated under (inference_only and
    pace_only) and which never change its numbers (inference_only train settings and
    pace_only ones)."""
    return tuple(
        f.name for f in dataclasses.fields(config) if any(f.metadata.get(r) for r in roles)
    )


def canonical_json(data: Any) -> str:
    """Return JSON with sorted keys and no spaces: the same data always gives the same text."""
    return json.dumps(to_dict(data), sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run; its canonical JSON hashes to the run's folder name.

    `versions` holds the code versions its numbers depend on (the method's, the suite's, the
    training loop's), `task_settings` the task's catalogue row as observed (camera, crop box,
    agent_pos definition, episode length, success rule, ...): a changed camera or a bumped
    method version gives a new run id, so old runs are never resumed as new ones.
    """

    method: str
    task: str
    seed: int
    profile: str
    policy: Mapping[str, Any]
    train: Mapping[str, Any]
    versions: Mapping[str, int] = field(default_factory=dict)
    task_settings: Mapping[str, Any] = field(default_factory=dict)

    def canonical(self) -> str:
        """Return the canonical JSON of the spec."""
        return canonical_json(self)

    @property
    def run_id(self) -> str:
        """Return the first 12 hex digits of the sha256 of the canonical JSON."""
        return hashlib.sha256(self.canonical().encode()).hexdigest()[:12]


def make_spec(
    method: str,
    task: str,
    seed: int,
    profile: str,
    policy_cfg: Any,
    train_cfg: TrainConfig,
    versions: Mapping[str, int] | None = None,
    task_settings: Mapping[str, Any] | None = None,
) -> RunSpec:
    """Return the RunSpec of resolved configs, leaving inference-only fields out of its hash."""
    return RunSpec(
        method=method,
        task=task,
        seed=int(seed),
        profile=profile,
        policy=training_dict(policy_cfg),
        train=training_dict(train_cfg),
        versions=dict(versions or {}),
        task_settings=to_dict(dict(task_settings or {})),
    )
