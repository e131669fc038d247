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


def _rejecting(monkeypatch, reject):
    """Make the fake expert fail on the env seeds `reject` picks; return the seeds rolled."""
    rolled, real = [], demos.record_episode

    def record(env, expert, env_seed, length, on_step=None):
        rolled.append(env_seed)
        episode, successes, last = real(env, expert, env_seed, length, on_step)
        return (episode, 0, False) if reject(env_seed) else (episode, successes, last)

    monkeypatch.setattr(demos, "record_episode", record)
    return rolled


def _same(a, b):
    sa, sb = read_store(a), read_store(b)
    keys = ("seeds", "attempted_seeds", "success_steps")
    return sa.digest() == sb.digest() and all(sa.attrs[k] == sb.attrs[k] for k in keys)


def test_a_demo_set_is_cut_from_a_larger_one_or_grown_from_a_smaller_one(
    fake_suite, tmp_path, monkeypatch
):
    """2 or 5 demos are the first episodes of the 10-demo set, so they are read from it, and
    20 go on from it: each store is the one generating from scratch writes."""
    rolled = _rejecting(monkeypatch, lambda s: s % 6 == 2)  # attempts 1, 4, 7, ... fail
    gen = lambda n, root: demos.generate_demos("fake-reach", n, 16, 0, root, progress=False)  # noqa: E731
    fresh = {n: gen(n, tmp_path / "fresh") for n in (3, 5, 7)}
    rolled.clear()
    five = gen(5, tmp_path / "b")
    assert len(rolled) == len(read_store(five).attrs["attempted_seeds"]) == 7
    rolled.clear()
    assert _same(gen(3, tmp_path / "b"), fresh[3]) and rolled == []  # cut: nothing rolled
    assert _same(gen(7, tmp_path / "b"), fresh[7])  # grown from the 5-demo set ...
    assert rolled == [demos.demo_seed(0, a) for a in range(7, 10)]  # ... from attempt 7 on


def test_a_larger_set_never_rescues_a_count_that_generation_gives_up_on(
    fake_suite, tmp_path, monkeypatch
):
    """One demo may take 3 * 1 + 10 = 13 attempts; a 2-demo set whose first keep came at
    attempt 13 does not make one out of it."""
    _rejecting(monkeypatch, lambda s: s < demos.demo_seed(0, 13))
    demos.generate_demos("fake-reach", 2, 16, 0, tmp_path, progress=False)
    with pytest.raises(UserError, match="only 0 of 13"):
        demos.generate_demos("fake-reach", 1, 16, 0, tmp_path, progress=False)
    assert not demos.demo_path("fake", "fake-reach", 1, 16, 0, tmp_path).exists()


def test_a_killed_writes_temporary_is_removed_by_the_next_run(fake_suite, tmp_path):
    """A store write killed mid-way leaves .<store>.<random>.tmp/: the next run that uses the
    folder removes it once no writer holds that store's lock; a fresh one, or one whose
    store a live writer has locked, is kept until it is an hour old."""
    import fcntl
    import os
    import time

    path = demos.demo_path("fake", "fake-reach", 2, 16, 0, tmp_path)
    folder = path.parent

    def temporary(store, age_s):
        tmp = folder / f".{store}.x{len(list(folder.iterdir()))}abc.tmp"
        (tmp / "data").mkdir(parents=True)
        (tmp / "data" / "0.0").write_bytes(b"x")
        for p in (tmp, tmp / "data", tmp / "data" / "0.0"):
            os.utime(p, (time.time() - age_s, time.time() - age_s))
        return tmp

    folder.mkdir(parents=True)
    killed = temporary(path.name, 120)  # this run's own store, its writer gone
    other = temporary("n5_p16_s0.zarr", 120)  # another store of the folder, its writer gone
    fresh = temporary("n7_p16_s0.zarr", 5)  # being written now
    busy = temporary("n9_p16_s0.zarr", 120)
    ancient = temporary("n9_p16_s0.zarr", 7200)
    fd = os.open(folder / "n9_p16_s0.zarr.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # a live writer of n9
    try:
        assert demos.generate_demos("fake-reach", 2, 16, 0, tmp_path, progress=False) == path
    finally:
        os.close(fd)
    assert not killed.exists() and not other.exists() and not ancient.exists()
    assert fresh.exists() and busy.exists()
    assert read_store(path).n_episodes == 2
