"""mp1bench: a benchmark harness for generative point-cloud manipulation policies."""

from typing import Any

from mp1bench.errors import UserError

__all__ = ["Policy", "Shapes", "UserError", "__version__", "load_policy"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """Import `load_policy`, `Policy` and `Shapes` on first use (they import torch)."""
    if name == "load_policy":
        from mp1bench.pretrained import load_policy

        return load_policy
    if name in ("Policy", "Shapes"):
        from mp1bench import interface

        return getattr(interface, name)
    raise AttributeError(f"module 'mp1bench' has no attribute {name!r}")
