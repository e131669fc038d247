"""The TaskSuite interface that every task plugin (Meta-World, Adroit, a user's own) implements."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class TaskInfo:
    """One catalogue row: what a task is and how it is observed."""

    name: str
    suite: str
    difficulty: str  # easy | medium | hard | very_hard | adroit | outside_table1
    in_table1: bool
    points: int
    episode_length: int
    camera: str
    crop_min: tuple[float, float, float]
    crop_max: tuple[float, float, float]
    agent_pos_dim: int
    action_dim: int
    success_rule: str  # "any" (success at any step) | "final" (goal achieved at the end)
    extra: dict[str, Any] = field(default_factory=dict)


class Expert(Protocol):
    """A scripted or planning expert: maps the env's raw state to an action."""

    def __call__(self, env: Any, obs: dict[str, np.ndarray]) -> np.ndarray: ...


@runtime_checkable
class TaskSuite(Protocol):
    """A suite plugin registered under the `mp1bench.tasks` entry-point group."""

    name: str

    def task_names(self) -> list[str]:
        """Return the names of every task in the suite."""
        ...

    def task_info(self, task: str) -> TaskInfo:
        """Return the catalogue row of `task` (raises UserError if unknown)."""
        ...

    def make_env(self, task: str, seed: int, num_points: int) -> Any:
        """Return a gymnasium-style env with observation {"point_cloud": (N, 3) float32,
        "agent_pos": (Ds,) float32} and `info["success"]`."""
        ...

    def expert(self, task: str) -> Expert:
        """Return the expert used to generate demos for `task`."""
        ...
