"""Shared fixtures: one demo root for the whole session, so demos are generated once."""

import os

import pytest


@pytest.fixture(scope="session")
def data_root(tmp_path_factory):
    """A session-wide demo root (demos are reused across tests, as in real use)."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(autouse=True)
def _quiet_env(monkeypatch):
    monkeypatch.setenv("TQDM_DISABLE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
