"""The one format of a finished run's weights (final.pt): a self-describing file that holds
the EMA weights (the normaliser is a buffer among them), the run spec with its code versions,
the shapes and the whole policy config, so that a policy is rebuilt from it alone (no demos,
experiment or profile at hand). `pack` makes it, `check` reads it back; the run's folder
(`RunRecords.save_weights` / `load_weights`) stores it.

Weights written before schema 1 hold only `ema` and `spec` (their shapes are rebuilt from the
spec); from schema 2 on they also hold their `run_id` and `method_version`, and weights found
through a run are refused when they belong to another run (older weights: their spec's hash
is compared)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from mp1bench.config import RunSpec, to_dict
from mp1bench.errors import UserError

WEIGHTS_SCHEMA = 2
"""Version of final.pt's layout: 1 adds `schema`, `shapes`, `policy_config` to `ema`, `spec`;
2 adds `run_id` and `method_version`."""


def pack(spec: RunSpec, policy: Any, pcfg: Any) -> dict[str, Any]:
    """Return what final.pt holds for `policy` (a module with `shapes`), the EMA model of run
    `spec` built with policy config `pcfg`; tensors on the CPU, so any machine loads it."""
    return {
        "schema": WEIGHTS_SCHEMA,
        "run_id": spec.run_id,
        "method_version": getattr(type(policy), "version", 1),
        "ema": {k: v.detach().cpu() for k, v in policy.state_dict().items()},
        "spec": to_dict(spec),
        "shapes": dataclasses.asdict(policy.shapes),
        "policy_config": to_dict(pcfg),
    }


def owner(data: dict[str, Any]) -> str | None:
    """Return the run id that final weights `data` belong to: their `run_id` (written from
    weights schema 2 on), else their spec's hash; None when they hold neither."""
    found = data.get("run_id")
    if isinstance(found, str):
        return found
    if not isinstance(data.get("spec"), dict):
        return None
    try:
        return RunSpec(**data["spec"]).run_id
    except (TypeError, ValueError):  # a spec of unknown fields: nothing to compare
        return None


def check_owner(data: dict[str, Any], run_id: str, path: Path) -> None:
    """Raise UserError (one line) when the final weights `data` read from `path` belong to a
    run other than `run_id` (weights copied from another seed, method or task)."""
    found = owner(data)
    if found is None or found == run_id:
        return
    spec: dict[str, Any] = data["spec"] if isinstance(data.get("spec"), dict) else {}
    what = ", ".join(f"{k} {spec[k]}" for k in ("method", "task", "seed") if k in spec)
    raise UserError(
        f"{path} holds run {found}'s weights{f' ({what})' if what else ''}, not run "
        f"{run_id}'s; move them away"
    )


def check(data: Any, path: Path, run_id: str | None = None) -> dict[str, Any]:
    """Return `data`, read from `path`, if it is a run's final weights (of `run_id` when
    given); raise UserError (one line) otherwise."""
    if not isinstance(data, dict) or "ema" not in data or "spec" not in data:
        raise UserError(f"{path} is not a run's final weights (no `ema` and `spec`); delete it")
    if run_id is not None:
        check_owner(data, run_id, path)
    return data
