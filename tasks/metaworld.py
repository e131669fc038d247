"""The Meta-World v3 task suite: catalogue from metaworld.toml, point-cloud env adapter, experts."""

from __future__ import annotations

import re
import tomllib
import warnings
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from mp1bench.config import did_you_mean
from mp1bench.envs.base import PointCloudEnv, TaskInfo
from mp1bench.envs.render import import_mujoco, select_gl_backend
from mp1bench.errors import UserError

# Meta-World's scripted experts warn on every clipped action: known noise, not the user's
warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high", category=UserWarning)

select_gl_backend()  # before anything imports mujoco: MuJoCo reads MUJOCO_GL at import

CATALOGUE = Path(__file__).with_name("metaworld.toml")
DIFFICULTIES = ("easy", "medium", "hard", "very_hard", "outside_table1")
_INFO_FIELDS = set(TaskInfo.__dataclass_fields__) - {"name", "suite", "extra", "in_table1"}


@cache
def _catalogue() -> dict[str, TaskInfo]:
    """Return {task: TaskInfo} parsed from metaworld.toml (raises UserError if malformed)."""
    try:
        raw = tomllib.loads(CATALOGUE.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read the Meta-World catalogue {CATALOGUE}: {exc}") from exc
    defaults = dict(raw.get("defaults", {}))
    rows: dict[str, TaskInfo] = {}
    for name, entry in raw.get("tasks", {}).items():
        row = dict(defaults)
        row.update({"difficulty": entry} if isinstance(entry, str) else dict(entry))
        row["objects"] = tuple(raw.get("objects", {}).get(name, ()))
        if row.get("difficulty") not in DIFFICULTIES:
            raise UserError(f"{CATALOGUE}: task {name!r} has difficulty {row.get('difficulty')!r}")
        known = {k: row.pop(k) for k in list(row) if k in _INFO_FIELDS}
        rows[name] = TaskInfo(
            name=name,
            suite="metaworld",
            in_table1=known["difficulty"] != "outside_table1",
            crop_min=tuple(float(x) for x in known.pop("crop_min")),
            crop_max=tuple(float(x) for x in known.pop("crop_max")),
            extra={"env_id": f"{name}-v3-goal-observable", **row},
            **known,
        )
    return rows


class MetaWorldPointCloudEnv(PointCloudEnv):
    """A Meta-World v3 env observed as a world-frame point cloud plus 9-d gripper state.

    `reset(seed=None) -> (obs, info)` and `step(action) -> (obs, reward, terminated,
    truncated, info)` follow gymnasium; obs is {"point_cloud": (N, 3) float32, "agent_pos":
    (9,) float32}; info["success"] is a bool. Every reset draws a new object/goal placement
    from the env's own generator (seeded at construction, or by `reset(seed=...)`). The raw
    metaworld env is `unwrapped_mw` and its last 39-d state observation `last_state`.
    """

    def __init__(self, info: TaskInfo, seed: int, num_points: int) -> None:
        mujoco = import_mujoco()
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE

        num_points = self.check_points(num_points)
        mw = ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[info.extra["env_id"]](seed=int(seed))
        mw._freeze_rand_vec = False  # a new object/goal placement on every reset ...
        mw.seeded_rand_vec = True  # ... drawn from mw.np_random, not the global numpy state
        mw.max_path_length = int(info.episode_length)
        self.unwrapped_mw = mw
        self.action_space = mw.action_space
        model = mw.model
        extra = info.extra
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, info.camera)
        if cam_id >= 0 and "camera_pos" in extra:
            model.cam_pos[cam_id] = np.asarray(extra["camera_pos"], dtype=np.float64)
        model.vis.map.znear = float(extra.get("znear", model.vis.map.znear))
        model.vis.map.zfar = float(extra.get("zfar", model.vis.map.zfar))
        mujoco.mj_forward(model, mw.data)
        self._init_observation(info, num_points, model)
        self.last_state: np.ndarray = np.zeros(39)

    def set_episode_length(self, length: int) -> None:
        """Make episodes `length` steps long (metaworld's own limit follows)."""
        super().set_episode_length(length)
        self.unwrapped_mw.max_path_length = int(length)

    def _sim_data(self) -> Any:
        return self.unwrapped_mw.data

    def _agent_pos(self) -> np.ndarray:
        data = self.unwrapped_mw.data
        return np.concatenate(
            [
                self.unwrapped_mw.get_endeff_pos(),  # the hand body, as DP3's robot state
                data.site("rightEndEffector").xpos,
                data.site("leftEndEffector").xpos,
            ]
        )

    def _clip(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, -1.0, 1.0)

    def _raw_step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        return self.unwrapped_mw.step(action)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode (re-seeding the placement generator when `seed` is given)."""
        if seed is not None:
            self.unwrapped_mw.seed(int(seed))
        state, _ = self.unwrapped_mw.reset()
        self.last_state = np.asarray(state, dtype=np.float64)
        self.steps = 0
        return self._observe(), {"success": False}

    def close(self) -> None:
        """Free the renderer and the simulator (safe to call twice)."""
        self._camera.close()
        self.unwrapped_mw.close()


class MetaWorldExpert:
    """A scripted policy for one task, acting on the env's raw 39-d state: the catalogue's
    `expert` (tasks/metaworld_experts.py) where it names one, else metaworld's own."""

    def __init__(self, task: str, name: str | None = None) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        from tasks.metaworld_experts import EXPERTS

        self.task = task
        if name is not None and name not in EXPERTS:
            raise UserError(did_you_mean(f"{task} expert", name, list(EXPERTS)))
        self.policy = EXPERTS[name]() if name else ENV_POLICY_MAP[f"{task}-v3"]()

    def __call__(self, env: Any, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Return the (4,) float32 action for `env.last_state` (obs is unused)."""
        if env.steps == 0 and hasattr(self.policy, "reset"):  # a stateful expert's new episode
            self.policy.reset()
        # a copy: some policies (e.g. door-open) edit the observation they are given in place
        action = self.policy.get_action(np.array(env.last_state, dtype=np.float64))
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)


class MetaWorldSuite:
    """The `metaworld` entry of the `mp1bench.tasks` group."""

    name = "metaworld"
    version = 2  # 2: agent_pos[0:3] is the hand body (get_endeff_pos), not tcp_center

    def task_names(self) -> list[str]:
        """Return the 50 Meta-World v3 task names (without the -v3 suffix)."""
        return list(_catalogue())

    def task_info(self, task: str) -> TaskInfo:
        """Return the catalogue row of `task` (raises UserError with the closest name)."""
        rows = _catalogue()
        if task not in rows:
            base = re.sub(r"-v\d$", "", task)
            hint = f" (write {base!r} without the version suffix)" if base in rows else ""
            raise UserError(did_you_mean("Meta-World task", task, list(rows)) + hint)
        return rows[task]

    def make_env(self, task: str, seed: int, num_points: int) -> MetaWorldPointCloudEnv:
        """Return the point-cloud env of `task` seeded with `seed` (raises UserError)."""
        return MetaWorldPointCloudEnv(self.task_info(task), seed, num_points)

    def expert(self, task: str) -> MetaWorldExpert:
        """Return the scripted expert of `task` (raises UserError if unknown)."""
        return MetaWorldExpert(task, self.task_info(task).extra.get("expert"))


SUITE = MetaWorldSuite()
