"""`key=value` overrides and TOML files: parsing, and applying them to a frozen dataclass
config, type-checked through OmegaConf structured configs (one line for a bad key or value)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from mp1bench.checks import did_you_mean
from mp1bench.errors import UserError

T = TypeVar("T")


def load_named_toml(kind: str, name: str, folder: Path) -> tuple[Path, dict[str, Any]]:
    """Return (path, data) of the built-in `<folder>/<name>.toml` or of the file `name` if it
    ends in .toml. Raises UserError naming the known ones, or the TOML error."""
    path = Path(name) if name.endswith(".toml") else folder / f"{name}.toml"
    if path.is_dir():
        raise UserError(f"{kind} {path} is a folder, not a TOML file")
    if not path.exists():
        raise UserError(did_you_mean(kind, name, [p.stem for p in folder.glob("*.toml")]))
    if not path.is_file():  # a FIFO or device would block the read
        raise UserError(f"{kind} {path} is not a regular file")
    try:
        return path, tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{kind} {path} is not valid TOML: {exc}") from exc
    except OSError as exc:
        raise UserError(f"cannot read {kind} {path}: {exc.strerror or exc}") from exc


def parse_overrides(items: Iterable[str]) -> list[tuple[str, str]]:
    """Split `key=value` strings; raise UserError for an item without '=' or with an empty key."""
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"override {item!r} is not of the form key=value")
        pairs.append((key.strip(), value))
    return pairs


def apply_overrides(base: T, overrides: Iterable[str] | Mapping[str, Any], what: str = "") -> T:
    """Return a copy of the dataclass instance `base` with overrides applied and type-checked.

    `overrides` is a list of `key=value` strings (values parsed as YAML, as OmegaConf does) or a
    mapping of dotted keys to values. Raises UserError (one line) for an unknown key or a value
    of the wrong type; `what` names the config in the message.
    """
    if isinstance(overrides, Mapping):
        updates = [({k: _plain(v)}, f"{k}={v}") for k, v in overrides.items()]
    else:
        updates = [
            (OmegaConf.from_dotlist([f"{k}={v}"]), f"{k}={v}")
            for k, v in parse_overrides(overrides)
        ]
    if not updates:
        return base
    name = what or type(base).__name__
    cfg = OmegaConf.structured(base)
    OmegaConf.set_readonly(cfg, False)
    try:  # all at once (fast); on an error, one by one to name the culprit
        cfg = OmegaConf.merge(cfg, *[u for u, _ in updates])
    except OmegaConfBaseException:
        for update, label in updates:
            cfg = _merge_one(base, cfg, update, label, name)
    try:
        out = OmegaConf.to_object(cfg)
    except OmegaConfBaseException as exc:
        raise UserError(f"bad config for {name}: {str(exc).splitlines()[0]}") from exc
    for f in dataclasses.fields(out):  # type: ignore[arg-type]
        value = getattr(out, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise UserError(f"{name}.{f.name}={value} must be a finite number")
    return out  # type: ignore[return-value]


def _merge_one(base: Any, cfg: Any, update: Any, label: str, name: str) -> Any:
    try:
        return OmegaConf.merge(cfg, update)
    except ConfigKeyError as exc:
        key = label.partition("=")[0]
        names = [f.name for f in dataclasses.fields(base)]
        raise UserError(did_you_mean(f"key for {name}", key, names)) from exc
    except OmegaConfBaseException as exc:
        reason = getattr(exc, "msg", None) or str(exc)
        reason = reason.splitlines()[0].replace("'$VALUE' of type '$VALUE_TYPE'", "")
        raise UserError(f"bad value in override {label!r} for {name}: {reason}") from exc


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
