"""Expert demos: even demo seeds and odd evaluation seeds, the store's path, the keep rule, and
a fake suite's demos written once, reused, regenerated when stale, never half-written."""

import pytest

from mp1bench.data import demos
from mp1bench.data.store import read_store
from mp1bench.errors import UserError

N_SEEDS = demos.ATTEMPTS_PER_SEED


def test_final_rule_keeps_only_episodes_that_end_in_success():
    enough = demos.MIN_SUCCESS_STEPS
    assert demos.keep_episode(enough, True, "final")
    assert not demos.keep_episode(enough + 50, False, "final")
    assert demos.keep_episode(enough, False, "any")
    assert not demos.keep_episode(enough - 1, True, "final")


def test_demo_and_evaluation_seeds_never_collide():
    demo = {demos.demo_seed(s, a) for s in range(3) for a in (*range(50), N_SEEDS - 1)}
    evals = {demos.eval_seed(s, e) for s in range(3) for e in (*range(50), N_SEEDS - 1)}
    assert all(d % 2 == 0 for d in demo) and all(e % 2 == 1 for e in evals)
    assert len(demo) == len(evals) == 3 * 51
    assert demos.demo_seed(0, N_SEEDS - 1) < demos.demo_seed(1, 0)  # base seeds: disjoint ranges
    for bad in [(0, N_SEEDS), (0, -1), (-1, 0)]:
        with pytest.raises(UserError):
            demos.demo_seed(*bad)
        with pytest.raises(UserError):
            demos.eval_seed(*bad)


def test_a_store_is_filed_under_suite_task_and_its_sizes(tmp_path):
    path = demos.demo_path("metaworld", "push", 10, 512, 3, tmp_path)
    assert path == tmp_path / "metaworld" / "push" / "n10_p512_s3.zarr"


@pytest.fixture
def fake_suite(plugin_entry_points):
    plugin_entry_points("mp1bench.tasks", "fake", "mp1bench_fake:SUITE")
    from mp1bench.registry import find_task

    return find_task("fake-reach")


def test_demos_are_written_once_then_reused(fake_suite, tmp_path, monkeypatch):
    suite, info = fake_suite
    path = demos.generate_demos("fake-reach", 2, 16, 1, tmp_path, progress=False)
    assert path == demos.demo_path("fake", "fake-reach", 2, 16, 1, tmp_path)
    store = read_store(path)
    attrs = store.attrs
    assert store.n_episodes == 2 and store.arrays["point_cloud"].shape[1:] == (16, 3)
    assert set(attrs["seeds"]) <= set(attrs["attempted_seeds"])
    assert all(s % 2 == 0 and s >= demos.demo_seed(1, 0) for s in attrs["attempted_seeds"])
    assert min(attrs["success_steps"]) >= demos.MIN_SUCCESS_STEPS
    assert attrs["task_settings"] == info.settings() and attrs["points"] == 16
    assert demos.stale_reason(attrs, suite, info) is None

    def fail(*args, **kwargs):
        raise AssertionError("regenerated")

    with monkeypatch.context() as m:
        m.setattr(demos, "record_episode", fail)
        assert demos.generate_demos("fake-reach", 2, 16, 1, tmp_path, progress=False) == path
    monkeypatch.setattr(demos, "GENERATOR_VERSION", demos.GENERATOR_VERSION + 1)  # a new generator
    assert demos.stale_reason(attrs, suite, info).startswith("it has generator_version")
    demos.generate_demos("fake-reach", 2, 16, 1, tmp_path, progress=False)
    assert read_store(path).attrs["generator_version"] == demos.GENERATOR_VERSION


def test_stale_task_settings_are_named(fake_suite):
    suite, info = fake_suite
    changed = {**info.settings(), "episode_length": 5, "camera": "top"}
    attrs = {"generator_version": demos.GENERATOR_VERSION, "suite_version": 1}
    attrs["task_settings"] = changed
    assert demos.stale_reason(attrs, suite, info) == (
        "its task settings differ in camera, episode_length"
    )


def test_a_stop_signal_or_bad_sizes_write_nothing(fake_suite, tmp_path):
    with pytest.raises(demos.DemosStopped, match="signal 15"):
        demos.generate_demos("fake-reach", 2, 16, 0, tmp_path, progress=False, stop={"signal": 15})
    assert not demos.demo_path("fake", "fake-reach", 2, 16, 0, tmp_path).exists()
    with pytest.raises(UserError, match="need n >= 1"):
        demos.generate_demos("fake-reach", 0, 16, 0, tmp_path, progress=False)
