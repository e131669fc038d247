"""A policy from another installed package appears in the CLI through its entry point."""

from __future__ import annotations

import os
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


@pytest.mark.slow
def test_plugin_trains_and_evaluates_through_the_cli(installed_plugin, tmp_path, data_root):
    """The worked example of baselines/README.md, as a user runs it (a task outside Table 1,
    so that no experiment adds inference-only variants)."""
    run = subprocess.run(
        [*CLI, "train", "example_bc", "button-press-topdown", "--profile", "smoke",
         "--results", str(tmp_path), "--data", str(data_root)],
        capture_output=True, text=True, timeout=600, env={**os.environ, "TQDM_DISABLE": "1"},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert "top-5 success" in run.stdout
    evals = list(tmp_path.glob("records/*/evals.jsonl"))
    assert len(evals) == 1 and len(evals[0].read_text().splitlines()) == 3  # epochs 0, 1, 2
