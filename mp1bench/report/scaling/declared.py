"""What a scaling experiment file declares its report reads (its [analysis] table): the step
budgets of the budget tables, the shorter budget the answer sets the curves against, and the
steps figure's range."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mp1bench.errors import UserError

KEYS = ("budgets", "early", "steps_axis")


@dataclass(frozen=True)
class Early:
    """The shorter budget the answer reads: a profile's training steps (its Table 1)."""

    profile: str
    steps: int


@dataclass(frozen=True)
class Declared:
    """A scaling report's declared settings (see the module docstring)."""

    budgets: tuple[int, ...]
    early: Early
    steps_axis: tuple[float, float] | None = None

    @classmethod
    def of(cls, exp: dict[str, Any]) -> Declared:
        """Return experiment `exp`'s settings; raise UserError, in one line, for a missing or
        unknown key of its [analysis] table."""
        analysis = exp.get("analysis", {})
        where = f"experiment {exp['name']}: [analysis]"
        if unknown := sorted(set(analysis) - set(KEYS)):
            raise UserError(f"{where} has unknown key(s) {', '.join(unknown)}")
        if missing := [k for k in ("budgets", "early") if k not in analysis]:
            raise UserError(f"{where} names no {', '.join(missing)} (a scaling report reads it)")
        early = analysis["early"]
        axis = analysis.get("steps_axis")
        return cls(
            tuple(int(b) for b in analysis["budgets"]),
            Early(str(early["profile"]), int(early["steps"])),
            (float(axis[0]), float(axis[1])) if axis else None,
        )
