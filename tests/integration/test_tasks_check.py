"""Tasks checked and pictured on real Meta-World envs: segmentation-labelled clouds, the
visibility check, `mp1bench show` and rollout videos."""

import numpy as np
import pytest
from PIL import Image

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.data.demos import eval_seed
from mp1bench.envs.check import MIN_OBJECT_POINTS, check_task
from mp1bench.evaluate import expert_actor, rollout
from mp1bench.video import BAR

pytestmark = pytest.mark.slow


def test_labelled_cloud_is_the_observed_cloud_with_objects_on_it():
    suite, info = registry.find_task("door-open")
    env = suite.make_env("door-open", 0, 128)
    try:
        obs, _ = env.reset(seed=3)
        clouds = env.labelled_clouds((128, 512))
    finally:
        env.close()
    cloud, labels = clouds[128]
    np.testing.assert_array_equal(cloud, obs["point_cloud"])  # what the policy sees
    assert clouds[512][0].shape == (512, 3)
    assert np.sum(labels == 1) > 5 and np.sum(labels == 2) > 20  # robot and the door


def test_check_counts_success_and_visibility():
    result = check_task("button-press", episodes=2, vis_episodes=1, progress=False)
    assert result.successes == 2 and result.demo_s > 0
    for frame in ("reset", "mid"):
        assert result.min_points[(frame, 128)] >= MIN_OBJECT_POINTS
        assert result.min_points[(frame, 512)] > result.min_points[(frame, 128)]
    assert result.flags == []


def test_a_task_without_objects_is_flagged():
    assert check_task("reach", episodes=1, vis_episodes=1, progress=False).flags


def test_show_writes_a_png(tmp_path):
    out = tmp_path / "door.png"
    assert main(["show", "door-open", "--points", "128", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (1320, 462)


def test_rollout_video_frames(tmp_path):
    suite, info = registry.find_task("button-press")
    env = suite.make_env("button-press", 1, 64)
    env.set_episode_length(30)
    try:
        res = rollout(
            env,
            expert_actor(env, suite.expert("button-press")),
            [eval_seed(0, e) for e in range(2)],
            1,
            info.success_rule,
            video=1,
        )
    finally:
        env.close()
    assert len(res.videos) == 1  # only the first episode is recorded
    path = res.videos[0].save(tmp_path / "v.gif", res.success_step[0], np.zeros(3) - 1, np.ones(3))
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (2 * 128, 128 + BAR)
        assert im.n_frames == res.steps[0]  # the expert actor makes one call per step
