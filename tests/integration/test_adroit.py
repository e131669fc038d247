"""The Adroit suite: catalogue and aliases, point clouds from real renders, the MPPI expert."""

import numpy as np
import pytest

from mp1bench.errors import UserError
from mp1bench.registry import find_task
from tasks.adroit import SUITE

TABLE1 = ["adroit-door", "adroit-hammer", "adroit-pen"]


def test_catalogue_names_and_aliases():
    assert SUITE.task_names()[:3] == TABLE1
    assert [t for t in SUITE.task_names() if SUITE.task_info(t).in_table1] == TABLE1
    for alias in ("door", "pen"):
        suite, info = find_task(alias)
        assert suite.name == "adroit" and info.name == f"adroit-{alias}"
    for task in TABLE1:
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


def test_diagnostic_variants_copy_their_task_and_change_only_what_they_name():
    for task in SUITE.task_names()[3:]:
        info = SUITE.task_info(task)
        base = SUITE.task_info(info.extra["variant_of"])
        assert not info.in_table1 and info.difficulty == "outside_table1"
        mine, theirs = info.settings(), base.settings()
        changed = {k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k)}
        if info.extra.get("observation") == "state":
            assert changed == {"variant_of", "observation", "agent_pos_dim"}
        else:  # a demo recipe variant: only the planner
            assert changed == {"variant_of", "planner"}
        assert SUITE.expert(task).cost_name == SUITE.expert(base.name).cost_name


@pytest.mark.parametrize("task", ["adroit-door-state", "adroit-pen-state"])
def test_state_variant_observes_the_full_state_and_acts_like_its_task(task):
    """No cloud, the env's own observation as agent_pos; same seed, same expert actions."""
    base = SUITE.task_info(task).extra["variant_of"]
    runs = []
    for name in (task, base):
        env = SUITE.make_env(name, seed=0, num_points=16)
        try:
            expert = SUITE.expert(name, samples=3, horizon=2)
            obs, _ = env.reset(seed=4)
            actions = []
            for _ in range(3):
                actions.append(expert(env, obs))
                obs = env.step(actions[-1])[0]
            if name == task:
                assert obs["agent_pos"].shape == (SUITE.task_info(task).agent_pos_dim,)
                state = env.raw._get_obs().astype(np.float32)
                np.testing.assert_array_equal(obs["agent_pos"], state)
                assert obs["point_cloud"].shape == (16, 3) and not obs["point_cloud"].any()
            runs.append(np.array(actions))
        finally:
            env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def _recording(refine, plans):
    """Return `refine` that also appends each plan it returns to `plans`."""

    def wrapped(plan):
        plans.append(refine(plan))
        return plans[-1]

    return wrapped


def test_planner_smoothing_filters_what_is_executed():
    """e_t = b e_(t-1) + (1 - b) a_t of the plan's first action; b = 0 is the plan itself."""
    env = SUITE.make_env("door", seed=0, num_points=16)
    try:
        for b in (0.0, 0.6):
            expert = SUITE.expert("door", samples=3, horizon=3, smoothing=b)
            plans = []
            expert._refine = _recording(expert._refine, plans)
            obs, _ = env.reset(seed=2)
            last = np.zeros(env.action_space.shape)
            for _ in range(3):
                action = expert(env, obs)
                want = b * last + (1 - b) * plans[-1][0]
                np.testing.assert_allclose(action, want, atol=1e-6)
                last = action.astype(np.float64)
                obs = env.step(action)[0]
    finally:
        env.close()
    with pytest.raises(UserError, match="smoothing"):
        SUITE.expert("door", smoothing=1.0)


def test_feedback_planner_is_a_function_of_the_state():
    """Two calls from one state agree with feedback = true; plain MPPI's do not."""
    env = SUITE.make_env("door", seed=0, num_points=16)
    try:
        for feedback in (True, False):
            expert = SUITE.expert("door", samples=3, horizon=3, feedback=feedback)
            obs, _ = env.reset(seed=2)
            obs = env.step(expert(env, obs))[0]  # a history behind the state
            first, second = expert(env, obs), expert(env, obs)
            assert np.array_equal(first, second) == feedback
    finally:
        env.close()
