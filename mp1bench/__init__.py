"""mp1bench: a benchmark harness for generative point-cloud manipulation policies."""

from mp1bench.errors import UserError

__all__ = ["UserError", "__version__"]
__version__ = "0.1.0"
