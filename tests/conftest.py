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
