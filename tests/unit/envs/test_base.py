"""TaskInfo's settings (what run ids and demo stores carry) and PointCloudEnv's logic that needs
no render: steps counted and truncated, success a bool, the crop, points labelled by body."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from mp1bench.envs.base import PointCloudEnv, TaskInfo
from mp1bench.errors import UserError


def info(**kw):
    fields = dict(
        name="t",
        suite="s",
        difficulty="easy",
        in_table1=True,
        episode_length=3,
        camera="corner",
        crop_min=(-1, -1, -1),
        crop_max=(1, 1, 1),
        agent_pos_dim=2,
        action_dim=2,
        success_rule="any",
    )
    return TaskInfo(**{**fields, **kw})


def test_settings_are_how_a_task_is_observed_and_scored_as_plain_json():
    row = info(
        extra={"image_height": np.int64(96), "crop_out": [((0, 0, 0), (1, 1, 1))]},
        objects=("door",),
        robot="hand",
    )
    settings = row.settings()
    assert list(settings) == sorted(settings)
    assert set(settings) == {
        "action_dim",
        "agent_pos_dim",
        "camera",
        "crop_max",
        "crop_min",
        "crop_out",
        "episode_length",
        "image_height",
        "success_rule",
    }
    assert settings["crop_min"] == [-1, -1, -1] and settings["crop_out"] == [[[0, 0, 0], [1, 1, 1]]]
    assert type(settings["image_height"]) is int
    assert json.loads(json.dumps(settings)) == settings
    assert info(name="other", in_table1=False, robot="arm").settings() == info().settings()


class Scripted(PointCloudEnv):
    """A PointCloudEnv over a scripted step: no simulator, no camera."""

    def __init__(self, length=3, success=np.True_):
        self.task_info, self.episode_length, self.steps = info(), length, 0
        self.success, self.actions = success, []

    def _clip(self, action):
        return np.clip(action, -1, 1)

    def _raw_step(self, action):
        self.actions.append(action)
        return [0.5, 1], 1, False, False, {"success": self.success, "dist": 0.2}


def test_steps_are_counted_clipped_and_truncated_at_the_episode_length():
    env = Scripted(length=3)
    results = [env.step(np.array([[2.0, -0.5]]), observe=False) for _ in range(3)]
    assert [truncated for *_, truncated, _ in results] == [False, False, True]
    obs, reward, terminated, _, step_info = results[0]
    assert obs is None and reward == 1.0 and terminated is False
    assert step_info == {"success": True, "dist": 0.2} and type(step_info["success"]) is bool
    np.testing.assert_array_equal(env.actions[0], [1.0, -0.5])  # flattened, clipped
    assert env.actions[0].dtype == np.float32 and env.last_state.dtype == np.float64
    with pytest.raises(UserError, match="after the episode ended"):
        env.step(np.zeros(2), observe=False)
    env.set_episode_length(5)
    assert env.step(np.zeros(2), observe=False)[3] is False  # step 4 of 5


def test_no_success_key_is_no_success():
    env = Scripted(success=None)
    assert env.step(np.zeros(2), observe=False)[4]["success"] is False


def test_points_are_kept_inside_the_crop_box_and_outside_its_cut_out_boxes():
    env = Scripted()
    env.crop_min, env.crop_max = np.full(3, -1.0), np.full(3, 1.0)
    env.crop_out = [(np.array([0.0, 0.0, -1.0]), np.array([1.0, 1.0, 1.0]))]
    points = np.array([[-0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [2.0, 0.0, 0.0], [0.5, -0.5, 0.0]])
    np.testing.assert_array_equal(env._keep(points), [True, False, False, True])
    env.crop_out = []
    np.testing.assert_array_equal(env._keep(points), [True, True, False, True])


def test_bodies_are_labelled_by_the_subtree_they_belong_to():
    names = ["world", "base", "hand", "finger", "door", "handle", "table"]
    parents = [0, 0, 1, 2, 0, 4, 0]
    model = SimpleNamespace(
        nbody=len(names), body_parentid=parents, body=lambda i: SimpleNamespace(name=names[i])
    )
    env = Scripted()
    env.task_info = info(robot="hand", objects=("door", "table"))
    np.testing.assert_array_equal(env._body_classes(model), [0, 0, 1, 1, 2, 2, 3])
    env.task_info = info(objects=("drawer",))
    with pytest.raises(UserError, match="no body named drawer"):
        env._body_classes(model)


def test_a_cloud_needs_at_least_one_point():
    assert PointCloudEnv.check_points(np.int64(8)) == 8
    with pytest.raises(UserError, match="num_points must be >= 1"):
        PointCloudEnv.check_points(0)
