"""The TaskSuite interface that every task plugin (Meta-World, Adroit, a user's own) implements."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mp1bench.envs.pointcloud import (
    crop_mask,
    depth_to_points,
    farthest_point_indices,
    farthest_point_sample,
)
from mp1bench.envs.render import DepthCamera
from mp1bench.errors import UserError


@dataclass(frozen=True)
class TaskInfo:
    """One catalogue row: what a task is and how it is observed."""

    name: str
    suite: str
    difficulty: str  # the suite's difficulty group (Table-1 groups: see mp1bench/paper_data)
    in_table1: bool
    episode_length: int
    camera: str
    crop_min: tuple[float, float, float]
    crop_max: tuple[float, float, float]
    agent_pos_dim: int
    action_dim: int
    success_rule: str  # "any" (success at any step) | "final" (goal achieved at the end)
    extra: dict[str, Any] = field(default_factory=dict)
    # what the task is about, for `tasks check` and `show` (not part of a run's settings):
    objects: tuple[str, ...] = ()  # MuJoCo bodies whose subtrees are the task's objects
    robot: str = ""  # the MuJoCo body whose subtree is the robot

    def settings(self) -> dict[str, Any]:
        """Return how the task is observed and scored (every field but its name, suite,
        Table-1 grouping and the bodies named for checks): part of every run id and checked
        against every demo store."""
        skip = {"name", "suite", "difficulty", "in_table1", "extra", "objects", "robot"}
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
        self.task_info = info
        self.num_points = int(num_points)
        self.episode_length = int(info.episode_length)
        self.crop_min = np.asarray(info.crop_min, dtype=np.float32)
        self.crop_max = np.asarray(info.crop_max, dtype=np.float32)
        # boxes cut out of the crop box (catalogue `crop_out`: [[min xyz, max xyz], ...])
        self.crop_out = [
            (np.asarray(lo, dtype=np.float32), np.asarray(hi, dtype=np.float32))
            for lo, hi in info.extra.get("crop_out", [])
        ]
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
        depth = camera.render(data, box=(self.crop_min, self.crop_max))
        pos, mat = camera.pose(data)
        points = depth_to_points(depth, camera.fovy, pos, mat)
        points = points[self._keep(points)]
        if len(points) == 0:
            raise UserError(f"the crop box of {self.task_info.name!r} holds no points")
        cloud = farthest_point_sample(points, self.num_points, seed=None)
        return {
            "point_cloud": cloud.astype(np.float32),
            "agent_pos": np.asarray(self._agent_pos(), dtype=np.float32),
        }

    def render_rgb(self) -> np.ndarray:
        """Return the task camera's (H, W, 3) uint8 colour image of the current state."""
        return self._camera.rgb(self._sim_data())

    def _keep(self, points: np.ndarray) -> np.ndarray:
        """Return the mask of the points inside the crop box and outside every `crop_out` box."""
        keep = crop_mask(points, self.crop_min, self.crop_max)
        if self.crop_out:  # tested on the rows inside the box only: a quarter of the image
            inside = np.flatnonzero(keep)
            kept = points[inside]
            cut = np.zeros(len(inside), dtype=bool)
            for lo, hi in self.crop_out:
                cut |= crop_mask(kept, lo, hi)
            keep[inside[cut]] = False
        return keep

    def labelled_clouds(self, sizes: tuple[int, ...]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Return {n: (cloud (n, 3), labels (n,))} of the current state for each point count n:
        the cloud an env of n points observes now, and per point 0 for the rest (table, walls),
        1 for the robot (TaskInfo.robot's subtree), 2 + i for TaskInfo.objects[i]'s subtree,
        from MuJoCo's segmentation rendering through the same camera."""
        data = self._sim_data()
        camera = self._camera
        pos, mat = camera.pose(data)
        points = depth_to_points(camera.render(data), camera.fovy, pos, mat)
        geoms = camera.segment(data).reshape(-1)
        body_class = self._body_classes(camera.model)
        labels = np.where(geoms >= 0, body_class[camera.model.geom_bodyid[geoms.clip(0)]], 0)
        keep = self._keep(points)
        points, labels = points[keep], labels[keep]
        out = {}
        for n in sizes:
            idx = farthest_point_indices(points, int(n), seed=None)
            out[int(n)] = (points[idx].astype(np.float32), labels[idx].astype(np.int16))
        return out

    def _body_classes(self, model: Any) -> np.ndarray:
        """Return (nbody,) int16: 2 + i in objects[i]'s subtree, 1 in the robot's, else 0."""
        names = [model.body(i).name for i in range(model.nbody)]
        roots = {self.task_info.robot: 1} if self.task_info.robot else {}
        roots.update({name: 2 + i for i, name in enumerate(self.task_info.objects)})
        unknown = sorted(set(roots) - set(names))
        if unknown:
            raise UserError(f"{self.task_info.name}: no body named {', '.join(unknown)}")
        out = np.zeros(model.nbody, dtype=np.int16)
        for body in range(1, model.nbody):
            b = body
            while b > 0 and names[b] not in roots:
                b = int(model.body_parentid[b])
            out[body] = roots.get(names[b], 0) if b > 0 else 0
        return out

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
