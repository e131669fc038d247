"""End-to-end tests of the Meta-World suite: point clouds from real renders, demo generation."""

import numpy as np
import pytest

from mp1bench.data import demos
from mp1bench.data.store import read_store
from mp1bench.errors import UserError
from tasks.metaworld import SUITE


def test_catalogue_has_the_papers_split():
    names = SUITE.task_names()
    assert len(names) == 50 and "door-open" in names
    counts: dict[str, int] = {}
    for name in names:
        info = SUITE.task_info(name)
        counts[info.difficulty] = counts.get(info.difficulty, 0) + 1
        assert info.in_table1 == (info.difficulty != "outside_table1")
    assert counts == {"easy": 21, "medium": 4, "hard": 4, "very_hard": 5, "outside_table1": 16}
    with pytest.raises(UserError, match="door-open"):
        SUITE.task_info("door-opn")


@pytest.mark.slow
def test_pick_place_cloud_sees_the_object():
    info = SUITE.task_info("pick-place")
    env = SUITE.make_env("pick-place", seed=3, num_points=512)
    try:
        for seed in (None, 11):
            obs, _ = env.reset(seed=seed)
            pc, agent = obs["point_cloud"], obs["agent_pos"]
            assert pc.shape == (512, 3) and pc.dtype == np.float32
            assert agent.shape == (9,) and agent.dtype == np.float32
            assert np.all(pc >= np.array(info.crop_min) - 1e-6)
            assert np.all(pc <= np.array(info.crop_max) + 1e-6)
            mw = env.unwrapped_mw
            np.testing.assert_allclose(agent[:3], mw.get_endeff_pos(), atol=1e-5)  # DP3's hand
            assert np.abs(agent[:3] - mw.tcp_center).max() > 1e-3  # not the finger-pad mean
            # the puck is a cylinder (radius 2 cm, half-height 2 cm): its visible top centre
            half_height = mw.model.geom_size[mw.model.geom("objGeom").id][1]
            top = mw._get_pos_objects()[:3] + np.array([0.0, 0.0, half_height])
            assert np.linalg.norm(pc - top, axis=1).min() < 0.02
        obs, reward, terminated, truncated, info_ = env.step(np.zeros(4))
        assert isinstance(info_["success"], bool) and not terminated and not truncated
    finally:
        env.close()


@pytest.mark.slow
def test_demos_command_writes_successful_episodes_once(tmp_path, monkeypatch, capsys):
    from mp1bench.cli import main

    args = ["demos", "reach", "--n", "2", "--points", "128", "--seed", "1", "--data", str(tmp_path)]
    assert main(args) == 0
    path = tmp_path / "metaworld" / "reach" / "n2_p128_s1.zarr"
    assert capsys.readouterr().out.strip() == str(path)
    store = read_store(path)
    assert store.n_episodes == 2 and store.n_steps == 400
    assert store.arrays["point_cloud"].shape == (400, 128, 3)
    assert store.arrays["agent_pos"].shape == (400, 9)
    assert store.arrays["action"].shape == (400, 4)
    assert store.attrs["success"] == [True, True]
    assert min(store.attrs["success_steps"]) >= demos.MIN_SUCCESS_STEPS
    seeds = store.attrs["seeds"]
    assert all(s % 2 == 0 for s in seeds)
    assert all(demos.eval_seed(1, e) not in seeds for e in range(100))
    stamp = path.stat().st_mtime_ns

    def fail(*args, **kwargs):
        raise AssertionError("regenerated")

    monkeypatch.setattr(demos, "record_episode", fail)
    assert main(args) == 0
    assert path.stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_single_sample_depth_equals_the_multisampled_default():
    """DepthCamera renders without multisampling (a fifth faster): the same depth, frame for
    frame, as the model's default 4 samples, along an expert episode of two tasks."""
    from mp1bench.envs.render import DepthCamera

    for task in ("door-open", "pick-place"):
        env = SUITE.make_env(task, seed=5, num_points=128)
        expert = SUITE.expert(task)
        info = SUITE.task_info(task)
        mw = env.unwrapped_mw
        four = DepthCamera(mw.model, info.camera, 128, 128, samples=4)
        try:
            obs, _ = env.reset(seed=5)
            for _ in range(40):
                np.testing.assert_array_equal(env._camera.render(mw.data), four.render(mw.data))
                obs, *_ = env.step(expert(env, obs))
        finally:
            four.close()
            env.close()


def test_culled_render_keeps_every_point_of_the_crop_box():
    """Leaving out the geoms beyond a face of the crop box (the pedestal, the table, the
    floor) renders a cheaper image with the same points inside the box, bit for bit."""
    from mp1bench.envs.pointcloud import depth_to_points
    from mp1bench.envs.render import geoms_outside

    for task in ("door-open", "stick-pull"):
        env = SUITE.make_env(task, seed=3, num_points=128)
        expert, cam, data = SUITE.expert(task), env._camera, env.unwrapped_mw.data
        box = (env.crop_min, env.crop_max)
        try:
            obs, _ = env.reset(seed=3)
            for _ in range(30):
                assert len(geoms_outside(cam.model, data, cam.cam_id, *box)) >= 10
                full, culled = cam.render(data), cam.render(data, box=box)
                assert (full != culled).any()  # the left-out geoms were in view
                pose = cam.pose(data)
                a, b = (
                    depth_to_points(full, cam.fovy, *pose),
                    depth_to_points(culled, cam.fovy, *pose),
                )
                np.testing.assert_array_equal(a[env._keep(a)], b[env._keep(b)])
                np.testing.assert_array_equal(env._keep(a), env._keep(b))
                obs, *_ = env.step(expert(env, obs))
        finally:
            env.close()


@pytest.mark.slow
def test_early_stop_and_skipped_renders_keep_the_experts_outcomes():
    from mp1bench.data.demos import eval_seed
    from mp1bench.evaluate import expert_actor, rollout

    env = SUITE.make_env("drawer-close", seed=1, num_points=64)
    act = expert_actor(env, SUITE.expert("drawer-close"))
    seeds = [eval_seed(0, e) for e in range(3)]
    try:
        fast = rollout(env, act, seeds, 1, "any")
        env.can_skip_observe = False
        full = rollout(env, act, seeds, 1, "any", early_stop=False)
    finally:
        env.close()
    assert fast.success == full.success == [True] * 3
    assert fast.success_step == full.success_step and max(fast.steps) < 200 == min(full.steps)


def _expert_success(task: str, expert, seed: int) -> bool:
    env = SUITE.make_env(task, seed=0, num_points=64)
    try:
        obs, _ = env.reset(seed=seed)
        for _ in range(env.episode_length):
            _, _, _, truncated, info = env.step(expert(env, obs), observe=False)
            if info["success"] or truncated:
                return info["success"]
    finally:
        env.close()
    return False


@pytest.mark.parametrize(
    ("task", "seed"),
    [("stick-pull", demos.demo_seed(0, 0)), ("disassemble", demos.demo_seed(0, 13))],
)
def test_catalogue_experts_succeed_where_metaworlds_policy_misses(task, seed):
    from tasks.metaworld import MetaWorldExpert

    name = SUITE.task_info(task).extra["expert"]
    assert not _expert_success(task, MetaWorldExpert(task), seed)  # metaworld's own misses
    assert _expert_success(task, SUITE.expert(task), seed)  # the catalogue's succeeds
    assert SUITE.expert(task).policy.__class__ is MetaWorldExpert(task, name).policy.__class__
    with pytest.raises(UserError, match="stick-pull-handle-to-goal"):
        MetaWorldExpert(task, "stick-pull-handle")
