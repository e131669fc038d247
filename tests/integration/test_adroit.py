"""The Adroit suite: catalogue and aliases, point clouds from real renders, the MPPI expert."""

import numpy as np
import pytest

from mp1bench.errors import UserError
from mp1bench.registry import find_task
from tasks.adroit import SUITE


def test_catalogue_names_and_aliases():
    assert SUITE.task_names() == ["adroit-door", "adroit-hammer", "adroit-pen"]
    for alias in ("door", "pen"):
        suite, info = find_task(alias)
        assert suite.name == "adroit" and info.name == f"adroit-{alias}"
    for task in SUITE.task_names():
        info = SUITE.task_info(task)
        assert info.difficulty == "adroit" and info.in_table1 and info.success_rule == "final"
        assert info.agent_pos_dim == 24
    assert find_task("hammer")[0].name == "metaworld"  # a task name wins over an alias
    assert find_task("adroit-pen")[1] is find_task("pen")[1]
    with pytest.raises(UserError, match="adroit-door"):
        SUITE.task_info("adroit-dor")


def _key_point(task, env):
    """The simulator position a cloud must show: handle, hammer, pen (visible surface)."""
    data = env.data
    if task == "adroit-door":
        return data.site("S_handle").xpos.copy()
    return data.body("Object").xpos.copy()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("task", "actions", "near"),
    [("adroit-door", 28, 0.03), ("adroit-hammer", 26, 0.05), ("adroit-pen", 24, 0.03)],
)
def test_clouds_stay_in_the_crop_box_and_show_the_object(task, actions, near):
    info = SUITE.task_info(task)
    env = SUITE.make_env(task, seed=5, num_points=512)
    try:
        assert env.action_space.shape == (actions,) == (info.action_dim,)
        for seed in (None, 7):
            obs, _ = env.reset(seed=seed)
            pc, agent = obs["point_cloud"], obs["agent_pos"]
            assert pc.shape == (512, 3) and pc.dtype == np.float32
            assert agent.shape == (24,) and agent.dtype == np.float32
            assert np.all(pc >= np.array(info.crop_min) - 1e-6)
            assert np.all(pc <= np.array(info.crop_max) + 1e-6)
            lo, hi = info.extra["agent_pos_qpos"]
            np.testing.assert_allclose(agent, env.data.qpos[lo:hi], atol=1e-6)
            assert np.linalg.norm(pc - _key_point(task, env), axis=1).min() < near
        obs, _, terminated, truncated, step_info = env.step(np.full(actions, 3.0))  # clipped
        assert isinstance(step_info["success"], bool) and not terminated and not truncated
    finally:
        env.close()


@pytest.mark.slow
def test_door_expert_opens_the_door_with_a_small_budget():
    """A reduced budget (12 samples, horizon 12) over the first 100 steps of two seeds."""
    env = SUITE.make_env("door", seed=0, num_points=64)
    try:
        finals = []
        for seed in (0, 6):
            expert = SUITE.expert("door", samples=12, horizon=12)
            obs, _ = env.reset(seed=seed)
            for _ in range(100):
                obs, _, _, _, info = env.step(expert(env, obs))
            finals.append(info["success"])
        assert sum(finals) >= 1, finals
    finally:
        env.close()


@pytest.mark.slow
def test_expert_is_seeded_by_the_env_seed():
    env = SUITE.make_env("pen", seed=0, num_points=32)
    try:
        runs = []
        for _ in range(2):
            expert = SUITE.expert("pen", samples=4, horizon=3)
            obs, _ = env.reset(seed=4)
            actions = []
            for _ in range(3):
                actions.append(expert(env, obs))
                obs = env.step(actions[-1])[0]
            runs.append(np.array(actions))
        np.testing.assert_array_equal(runs[0], runs[1])
    finally:
        env.close()


@pytest.mark.parametrize("bad", [{"iterations": 0}, {"samples": 0}, {"knots": 0}])
def test_planner_rejects_empty_budgets(bad):
    with pytest.raises(UserError, match="must be >= 1"):
        SUITE.expert("pen", **bad)
