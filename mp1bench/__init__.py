"""mp1bench: a benchmark harness for generative point-cloud manipulation policies."""

from typing import Any

from mp1bench.errors import UserError

__all__ = ["UserError", "__version__", "load_policy"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """Import `load_policy` on first use (it imports torch and the registry)."""
    if name == "load_policy":
        from mp1bench.pretrained import load_policy

        return load_policy
    raise AttributeError(f"module 'mp1bench' has no attribute {name!r}")
