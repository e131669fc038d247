"""The TaskSuite interface that every task plugin (Meta-World, Adroit, a user's own) implements."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mp1bench.envs.pointcloud import crop, depth_to_points, farthest_point_sample
from mp1bench.errors import UserError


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

    def settings(self) -> dict[str, Any]:
        """Return how the task is observed and scored (every field but its name, suite and
        Table-1 grouping): part of every run id and checked against every demo store."""
        skip = {"name", "suite", "difficulty", "in_table1", "extra"}
        out = {k: v for k, v in self.__dict__.items() if k not in skip}
        out.update(self.extra)
        return to_plain(out)


def to_plain(value: Any) -> Any:
    """Return `value` with tuples as lists and numpy scalars as Python numbers (JSON-able)."""
    if isinstance(value, dict):
        return {str(k): to_plain(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple | np.ndarray):
        return [to_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class Expert(Protocol):
    """A scripted or planning expert: maps the env's raw state to an action."""

    def __call__(self, env: Any, obs: dict[str, np.ndarray]) -> np.ndarray: ...


@runtime_checkable
class TaskSuite(Protocol):
    """A suite plugin registered under the `mp1bench.tasks` entry-point group."""

    name: str
    version: int  # bump when the suite's code changes its observations or scoring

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


class PointCloudEnv:
    """Shared episode bookkeeping and observation of the suites' point-cloud envs.

    A subclass calls `check_points` and `_init_observation(info, num_points, model)` in its
    constructor and implements `_sim_data()` (the MuJoCo data to render), `_agent_pos()`,
    `_clip(action)` and `_raw_step(action)` (the wrapped env's 5-tuple). `step` then counts
    steps, keeps the raw state in `last_state`, makes info["success"] a bool and truncates at
    the episode length.
    """

    task_info: TaskInfo
    num_points: int
    episode_length: int
    crop_min: np.ndarray
    crop_max: np.ndarray
    steps: int
    last_state: np.ndarray

    @staticmethod
    def check_points(num_points: int) -> int:
        """Return `num_points` as an int (raises UserError if below 1); call it before building
        the simulator, so that bad input leaves nothing open."""
        if num_points < 1:
            raise UserError(f"num_points must be >= 1, got {num_points}")
        return int(num_points)

    def _init_observation(self, info: TaskInfo, num_points: int, model: Any) -> None:
        """Set the task row, point count, episode length and crop box, and open the depth
        camera `info.camera` of `model`."""
        from mp1bench.envs.render import DepthCamera

        self.task_info = info
        self.num_points = int(num_points)
        self.episode_length = int(info.episode_length)
        self.crop_min = np.asarray(info.crop_min, dtype=np.float32)
        self.crop_max = np.asarray(info.crop_max, dtype=np.float32)
        self.steps = 0
        self._camera = DepthCamera(
            model,
            info.camera,
            int(info.extra.get("image_height", 128)),
            int(info.extra.get("image_width", 128)),
        )

    def set_episode_length(self, length: int) -> None:
        """Make episodes `length` steps long (the `episode_length` train setting)."""
        self.episode_length = int(length)

    def _sim_data(self) -> Any:
        raise NotImplementedError

    def _agent_pos(self) -> np.ndarray:
        raise NotImplementedError

    def _clip(self, action: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _raw_step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        raise NotImplementedError

    def _observe(self) -> dict[str, np.ndarray]:
        data = self._sim_data()
        camera = self._camera
        depth = camera.render(data)
        pos, mat = camera.pose(data)
        points = crop(depth_to_points(depth, camera.fovy, pos, mat), self.crop_min, self.crop_max)
        if len(points) == 0:
            raise UserError(f"the crop box of {self.task_info.name!r} holds no points")
        cloud = farthest_point_sample(points, self.num_points, seed=None)
        return {
            "point_cloud": cloud.astype(np.float32),
            "agent_pos": np.asarray(self._agent_pos(), dtype=np.float32),
        }

    can_skip_observe = True  # step(action, observe=False) skips the render (obs is None)

    def step(
        self, action: np.ndarray, observe: bool = True
    ) -> tuple[dict[str, np.ndarray] | None, float, bool, bool, dict[str, Any]]:
        """Apply `action` (clipped to the env's range); truncated is True at the episode length.
        With `observe=False` no point cloud is rendered and the observation is None."""
        if self.steps >= self.episode_length:
            raise UserError("step() called after the episode ended; call reset() first")
        act = self._clip(np.asarray(action, dtype=np.float32).reshape(-1))
        state, reward, terminated, truncated, info = self._raw_step(act)
        self.steps += 1
        self.last_state = np.asarray(state, dtype=np.float64)
        info = dict(info)
        info["success"] = bool(info.get("success", False))
        truncated = bool(truncated) or self.steps >= self.episode_length
        obs = self._observe() if observe else None
        return obs, float(reward), bool(terminated), truncated, info
