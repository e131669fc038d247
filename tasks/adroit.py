"""The Adroit task suite (door, hammer, pen): catalogue from adroit.toml, a point-cloud env
adapter over gymnasium-robotics' AdroitHand*-v1 envs; the MPPI expert is tasks/adroit_experts.py."""

from __future__ import annotations

import tomllib
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from mp1bench.config import did_you_mean
from mp1bench.envs.base import PointCloudEnv, TaskInfo
from mp1bench.envs.render import import_mujoco, select_gl_backend
from mp1bench.errors import UserError
from tasks.adroit_experts import AdroitPlanner

select_gl_backend()  # before anything imports mujoco: MuJoCo reads MUJOCO_GL at import

CATALOGUE = Path(__file__).with_name("adroit.toml")
_INFO_FIELDS = set(TaskInfo.__dataclass_fields__) - {"name", "suite", "extra", "in_table1"}


@cache
def _raw_catalogue() -> dict[str, Any]:
    """Return adroit.toml parsed (raises UserError if unreadable)."""
    try:
        return tomllib.loads(CATALOGUE.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read the Adroit catalogue {CATALOGUE}: {exc}") from exc


@cache
def _catalogue() -> dict[str, TaskInfo]:
    """Return {task: TaskInfo} built from adroit.toml (defaults overridden per task)."""
    raw = _raw_catalogue()
    rows: dict[str, TaskInfo] = {}
    tasks = raw.get("tasks", {})
    for name, entry in tasks.items():
        base = tasks.get(entry.get("variant_of", ""), {})
        row = {**raw.get("defaults", {}), **base, **entry}
        row["planner"] = {**raw.get("planner", {}), **base.get("planner", {})}
        row["planner"].update(entry.get("planner", {}))
        known = {k: row.pop(k) for k in list(row) if k in _INFO_FIELDS}
        rows[name] = TaskInfo(
            name=name,
            suite="adroit",
            in_table1=known["difficulty"] != "outside_table1",
            crop_min=tuple(float(x) for x in known.pop("crop_min")),
            crop_max=tuple(float(x) for x in known.pop("crop_max")),
            objects=tuple(known.pop("objects", ())),
            extra=row,
            **known,
        )
    return rows


def _make_raw_env(env_id: str) -> Any:
    """Return the unwrapped gymnasium-robotics env `env_id` (no time limit or checker wrappers)."""
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gym.make(env_id).unwrapped


class AdroitPointCloudEnv(PointCloudEnv):
    """An Adroit env observed as a world-frame point cloud plus the 24 hand joint positions.

    `reset(seed=None) -> (obs, info)` and `step(action) -> (obs, reward, terminated,
    truncated, info)` follow gymnasium; obs is {"point_cloud": (N, 3) float32, "agent_pos":
    (24,) float32}; info["success"] is the env's goal_achieved at that step. A task with
    `observation = "state"` (the diagnostic variants) observes instead the env's own full
    low-dimensional observation as agent_pos and an all-zero cloud: no perception at all.
    Every episode has an integer `episode_seed` (the one given to reset, else drawn from a
    generator seeded at construction), which the planning expert uses to seed itself. `raw`
    is the gymnasium-robotics env; `model`/`data` its MuJoCo model and data.
    """

    def __init__(self, info: TaskInfo, seed: int, num_points: int) -> None:
        import_mujoco()
        num_points = self.check_points(num_points)
        lo, hi = info.extra["agent_pos_qpos"]
        self._agent_slice = slice(int(lo), int(hi))
        self.raw = _make_raw_env(info.extra["env_id"])
        self.model, self.data = self.raw.model, self.raw.data
        self.action_space = self.raw.action_space
        self._init_observation(info, num_points, self.model)
        self._state_only = info.extra.get("observation", "cloud") == "state"
        self._seeds = np.random.default_rng(int(seed))
        self.episode_seed = int(seed)
        self.episode_id = 0
        self.last_state: np.ndarray = np.zeros(0)

    def _sim_data(self) -> Any:
        return self.data

    def _agent_pos(self) -> np.ndarray:
        return self.data.qpos[self._agent_slice]

    def _clip(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self.action_space.low, self.action_space.high)

    def _raw_step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        return self.raw.step(action)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode; `seed` fixes the env's placement draw (and the expert's seed)."""
        self.episode_seed = int(seed) if seed is not None else int(self._seeds.integers(2**31))
        state, _ = self.raw.reset(seed=self.episode_seed, options=options)
        self.last_state = np.asarray(state, dtype=np.float64)
        self.episode_id += 1
        self.steps = 0
        return self._observe(), {"success": False}

    def _observe(self) -> dict[str, np.ndarray]:
        if not self._state_only:
            return super()._observe()
        return {
            "point_cloud": np.zeros((self.num_points, 3), dtype=np.float32),
            "agent_pos": np.asarray(self.raw._get_obs(), dtype=np.float32),
        }

    def observe(self) -> dict[str, np.ndarray]:
        """Return the observation of the simulator's current state (after a state import)."""
        return self._observe()

    def close(self) -> None:
        """Free the renderer and the simulator (safe to call twice)."""
        self._camera.close()
        self.raw.close()


class AdroitSuite:
    """The `adroit` entry of the `mp1bench.tasks` group."""

    name = "adroit"
    version = 1

    @property
    def aliases(self) -> dict[str, str]:
        """Return {short name: task}, e.g. {"door": "adroit-door"}."""
        return dict(_raw_catalogue().get("aliases", {}))

    def task_names(self) -> list[str]:
        """Return the Adroit task names: the three of Table 1, then their diagnostic variants."""
        return list(_catalogue())

    def task_info(self, task: str) -> TaskInfo:
        """Return the catalogue row of `task` or of its alias (raises UserError if unknown)."""
        rows = _catalogue()
        task = self.aliases.get(task, task)
        if task not in rows:
            raise UserError(did_you_mean("Adroit task", task, list(rows)))
        return rows[task]

    def make_env(self, task: str, seed: int, num_points: int) -> AdroitPointCloudEnv:
        """Return the point-cloud env of `task` seeded with `seed` (raises UserError)."""
        return AdroitPointCloudEnv(self.task_info(task), seed, num_points)

    def expert(self, task: str, **overrides: Any) -> AdroitPlanner:
        """Return the MPPI expert of `task`; `overrides` replace planner parameters."""
        info = self.task_info(task)
        params = {**info.extra["planner"], **overrides}
        cost = info.extra.get("variant_of", info.name).removeprefix("adroit-")
        return AdroitPlanner(info.name, cost, params)


SUITE = AdroitSuite()
