"""Shared fixtures: one demo root for the whole session, so demos are generated once; one
torch thread per test process (the tests' nets are tiny: a second thread buys nothing alone,
and costs up to 7x when a sweep or another test process shares the cores)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before torch is imported, also for subprocesses

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))


@pytest.fixture(scope="session")
def data_root(tmp_path_factory):
    """A session-wide demo root (demos are reused across tests, as in real use)."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(autouse=True)
def _quiet_env(monkeypatch):
    monkeypatch.setenv("TQDM_DISABLE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")


FIXTURE_PLUGINS = os.path.join(os.path.dirname(__file__), "fixtures", "fakeplugin")


@pytest.fixture
def plugin_entry_points(monkeypatch):
    """Return add(group, name, "module:object"): entry points seen by the registry in this
    process only, importable from tests/fixtures/fakeplugin (nothing is installed)."""
    from importlib import metadata

    from mp1bench import registry

    monkeypatch.syspath_prepend(FIXTURE_PLUGINS)
    extra: list[metadata.EntryPoint] = []
    real = registry._entry_points

    def entry_points(group):
        return (*real(group), *(ep for ep in extra if ep.group == group))

    monkeypatch.setattr(registry, "_entry_points", entry_points)
    monkeypatch.setattr(registry, "refresh", lambda: None)

    def add(group: str, name: str, value: str) -> None:
        extra.append(metadata.EntryPoint(name, value, group))

    return add
