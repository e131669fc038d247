"""A policy from another installed package appears in the CLI through its entry point."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PLUGIN = ROOT / "examples" / "plugin_policy"
CLI = [sys.executable, "-m", "mp1bench"]


def pip(*args: str) -> subprocess.CompletedProcess:
    """Run pip of this interpreter; return the finished process."""
    cmd = [sys.executable, "-m", "pip", "--disable-pip-version-check", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def installed_plugin():
    """Install the example plugin (editable, offline) for the tests; uninstall it after."""
    done = pip("install", "--no-deps", "--no-build-isolation", "-e", str(PLUGIN))
    assert done.returncode == 0, done.stderr
    yield
    pip("uninstall", "-y", "mp1bench-example-policy")


def test_plugin_listed_and_configurable(installed_plugin):
    listing = subprocess.run([*CLI, "list", "policies"], capture_output=True, text=True)
    assert listing.returncode == 0, listing.stderr
    assert "example_bc" in listing.stdout
    config = subprocess.run(
        [*CLI, "config", "example_bc", "mid_blocks=2", "--json"], capture_output=True, text=True
    )
    assert config.returncode == 0, config.stderr
    assert '"mid_blocks": 2' in config.stdout
    assert '"down_dims"' in config.stdout
