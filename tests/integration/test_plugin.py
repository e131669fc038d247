"""A policy from another installed package appears in the CLI through its entry point."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PLUGIN = ROOT / "examples" / "plugin_policy"
CLI = [sys.executable, "-m", "mp1bench"]


@pytest.fixture(scope="module")
def installed_plugin(plugins_on_path):
    """The example plugin, seen as installed (dist-info on PYTHONPATH); nothing is installed."""
    plugins_on_path("example_policy")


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
