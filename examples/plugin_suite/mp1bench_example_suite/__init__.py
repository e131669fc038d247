"""An example mp1bench task-suite plugin: three Meta-World tasks observed through the model's
`topview` camera instead of `corner2`. It reuses the built-in Meta-World env adapter and
experts; only the catalogue rows differ, so runs of it never mix with the built-in tasks'."""

from __future__ import annotations

import dataclasses

from mp1bench.config import did_you_mean
from mp1bench.envs.base import TaskInfo
from mp1bench.errors import UserError
from tasks.metaworld import SUITE as METAWORLD
from tasks.metaworld import MetaWorldPointCloudEnv

# this suite's task -> the Meta-World task it observes differently
TASKS = {
    "topview-button-press-topdown": "button-press-topdown",
    "topview-drawer-close": "drawer-close",
    "topview-reach": "reach",
}


class TopViewSuite:
    """The `mw_topview` entry of the `mp1bench.tasks` group (see mp1bench.envs.base.TaskSuite)."""

    name = "mw_topview"
    version = 1  # bump when a change here changes observations or scoring

    def task_names(self) -> list[str]:
        """Return the suite's task names."""
        return list(TASKS)

    def task_info(self, task: str) -> TaskInfo:
        """Return the Meta-World row of the task, seen from `topview` (its own camera pose)."""
        if task not in TASKS:
            raise UserError(did_you_mean("mw_topview task", task, TASKS))
        base = METAWORLD.task_info(TASKS[task])
        extra = {k: v for k, v in base.extra.items() if k != "camera_pos"}  # the model's pose
        return dataclasses.replace(
            base,
            name=task,
            suite=self.name,
            difficulty="outside_table1",
            in_table1=False,
            camera="topview",
            extra=extra,
        )

    def make_env(self, task: str, seed: int, num_points: int) -> MetaWorldPointCloudEnv:
        """Return the point-cloud env of `task` (the built-in Meta-World adapter)."""
        return MetaWorldPointCloudEnv(self.task_info(task), seed, num_points)

    def expert(self, task: str):
        """Return Meta-World's scripted expert of the underlying task (it acts on state)."""
        self.task_info(task)
        return METAWORLD.expert(TASKS[task])


SUITE = TopViewSuite()
