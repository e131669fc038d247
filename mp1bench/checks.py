"""Value checks whose failures are one line (UserError): unknown names with the closest known
one, unknown keys, types, choices, ranges. Every "did you mean" of the project is written here.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Any

from mp1bench.errors import UserError


def did_you_mean(kind: str, name: str, known: Iterable[str]) -> str:
    """Return the one-line message for an unknown `name` of `kind`, suggesting the closest of
    `known` (every "did you mean" of the project is written here)."""
    known = sorted(known)
    alias = ALIASES.get(str(name).lower())
    close = [alias] if alias in known else difflib.get_close_matches(str(name), known, 1, 0.5)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    listing = ", ".join(known) if known else "(none)"
    if len(known) > 12 and close:  # a long list helps less than the one name
        listing = f"{len(known)} names (`mp1bench config METHOD` prints the settings)"
    return f"unknown {kind} {name!r}.{hint} Known: {listing}"


ALIASES = {  # names users bring from other codebases, and what they are called here
    "learning_rate": "lr",
    "learningrate": "lr",
    "num_epochs": "epochs",
    "n_epochs": "epochs",
    "batch": "batch_size",
    "bs": "batch_size",
    "num_demos": "n_demos",
    "demos": "n_demos",
    "n_points": "num_points",
    "points": "num_points",
    "num_inference_steps": "ddim_steps",
    "guidance_scale": "cfg_scale",
}


def check_keys(kind: str, data: Mapping[str, Any], known: Iterable[str]) -> None:
    """Raise UserError for the first key of `data` that is not in `known` (`kind` names what
    the keys are, e.g. "key in profile cpu [train]")."""
    known = set(known)
    for key in data:
        if key not in known:
            raise UserError(did_you_mean(kind, key, known))


def check_type(where: str, value: Any, kind: type | tuple[type, ...], what: str) -> None:
    """Raise UserError unless `value` is an instance of `kind` (`what` describes it)."""
    if not isinstance(value, kind) or isinstance(value, bool) and bool not in _tuple(kind):
        raise UserError(f"{where} must be {what}, got {value!r}")


def _tuple(kind: type | tuple[type, ...]) -> tuple[type, ...]:
    return kind if isinstance(kind, tuple) else (kind,)


def check_choice(owner: str, name: str, value: Any, choices: Iterable[Any]) -> None:
    """Raise UserError unless `value` is one of `choices`."""
    choices = tuple(choices)
    if value not in choices:
        raise UserError(f"{owner}.{name}={value!r} is not one of {', '.join(map(str, choices))}")


def check_range(
    owner: str, name: str, value: float, lo: float, hi: float, open_hi: bool = False
) -> None:
    """Raise UserError unless lo <= value <= hi (value < hi with `open_hi`)."""
    if not (lo <= value < hi if open_hi else lo <= value <= hi):
        raise UserError(
            f"{owner}.{name}={value!r} must lie in [{lo}, {hi}{')' if open_hi else ']'}"
        )


def check_positive(owner: str, name: str, value: float, strict: bool = True) -> None:
    """Raise UserError unless value > 0 (value >= 0 when not `strict`)."""
    if not (value > 0 if strict else value >= 0):
        raise UserError(f"{owner}.{name}={value!r} must be {'> 0' if strict else '>= 0'}")
