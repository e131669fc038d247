"""What the command modules share: the parser class whose errors are one line, and the
parsing of list and seed arguments."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from mp1bench.errors import UserError


class Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors become UserError (one line, exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(f"{self.prog}: {message}")


def split(items: Sequence[str] | str | None) -> list[str]:
    """Return list arguments given as `a b`, `a,b` or both, flattened."""
    if isinstance(items, str):
        items = [items]
    return [x.strip() for item in items or [] for x in item.split(",") if x.strip()]


def seed(text: str | int) -> int:
    """Return a seed argument as an int >= 0 (raises UserError otherwise)."""
    try:
        seed = int(text)
    except ValueError:
        raise UserError(f"seed {text!r} is not an integer") from None
    if not 0 <= seed < 2**32:
        raise UserError(f"seed {seed} must lie in [0, 2**32 - 1] (numpy's seed range)")
    return seed


def profile_names() -> str:
    """Return "a | b | ..." of the built-in profiles (read from the folder: no import)."""
    folder = Path(__file__).resolve().parent.parent / "profiles"
    return " | ".join(sorted(p.stem for p in folder.glob("*.toml")))


def at_least_one(text: str) -> int:
    """Return an argument that counts something (--jobs) as an int >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise UserError(f"{text!r} is not an integer") from None
    if value < 1:
        raise UserError(f"{value} must be at least 1")
    return value


def add_roots(p: argparse.ArgumentParser, results: bool = True, data: bool = True) -> None:
    """Add the --results and --data options (where records and weights, and demos, go)."""
    if results:
        p.add_argument(
            "--results",
            default=None,
            help="results root (default $MP1BENCH_RESULTS, else the project's results/)",
        )
    if data:
        p.add_argument(
            "--data",
            default=None,
            help="demo root (default $MP1BENCH_DATA, else the project's data/)",
        )


def add_store_options(p: argparse.ArgumentParser, seed_help: str) -> None:
    """Add --points, --seed and --data: the options that name a demo store."""
    p.add_argument("--points", type=int, default=512, help="points per cloud (default 512)")
    p.add_argument("--seed", type=int, default=0, help=seed_help)
    add_roots(p, results=False)
