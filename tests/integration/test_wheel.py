"""The built wheel works without the source tree: installed into a fresh virtual environment
(offline, no editable install; the dependencies are the ones already installed, reached
through a path file), `mp1bench list`, `config` and `report` run on a small results folder."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def _run(cmd: list[str], cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # only the venv's paths
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy of the tree: building never writes into the checkout
    skip = (".venv", ".git", "results", "data", "build", "*.egg-info", "__pycache__")
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*skip))
    built = _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                  "-w", str(tmp / "dist"), str(src)], tmp)  # fmt: skip
    assert built.returncode == 0, built.stderr[-2000:]
    wheel = next((tmp / "dist").glob("mp1bench-*.whl"))
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    target = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp)
    purelib = Path(target.stdout.strip())
    inst = _run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                 str(purelib), str(wheel)], tmp)  # fmt: skip
    assert inst.returncode == 0, inst.stderr[-2000:]
    # the dependencies: this interpreter's site-packages as a plain path (its .pth files, the
    # editable install's finder among them, are not run from a path entry)
    (purelib / "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    return py, tmp


def test_installed_wheel_runs_list_config_and_report(wheel_env):
    py, tmp = wheel_env
    work = tmp / "work"  # not the checkout: nothing can be imported from the source tree
    work.mkdir()
    code = "import mp1bench, tasks; print(mp1bench.__file__, tasks.__file__)"
    where = _run([str(py), "-c", code], work)
    assert where.returncode == 0 and str(tmp / "venv") in where.stdout, where
    listing = _run([str(py), "-m", "mp1bench", "list", "policies"], work)
    assert listing.returncode == 0 and "mp1" in listing.stdout, listing.stderr
    config = _run([str(py), "-m", "mp1bench", "config", "mp1", "--profile", "cpu", "--json"], work)
    assert config.returncode == 0 and json.loads(config.stdout)["profile"] == "cpu"
    # a small results folder: one finished run's records, as a campaign commits them
    records = sorted((ROOT / "results" / "records").glob("*/summary.json"))
    results = work / "results"
    exp = work / "one.toml"
    if records:
        spec = json.loads((records[0].parent / "spec.json").read_text())["spec"]
        shutil.copytree(records[0].parent, results / "records" / records[0].parent.name)
        method, task, seed, profile = spec["method"], spec["task"], spec["seed"], spec["profile"]
    else:  # no committed record yet: a report of missing cells
        method, task, seed, profile = "mp1", "reach", 0, "cpu"
    exp.write_text(
        f'profile = "{profile}"\n[[grid]]\nmethods = ["{method}"]\ntasks = ["{task}"]\n'
        f"seeds = [{seed}]\n"
    )
    report = _run([str(py), "-m", "mp1bench", "report", str(exp), "--results", str(results),
                   "--out", str(work / "report")], work)  # fmt: skip
    assert report.returncode == 0, report.stderr[-2000:]
    text = (work / "report" / "REPORT.md").read_text()
    assert "Table 1: success rate" in text and "(paper" in text  # the packaged paper numbers
    if records:
        assert "1/1 runs done" in text
