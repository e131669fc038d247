"""Shared fixtures: one demo root for the whole session, so demos are generated once; one
torch thread per test process (the tests' nets are tiny: a second thread buys nothing alone,
and costs up to 7x when a sweep or another test process shares the cores)."""

import os
import sys
import tomllib
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before torch is imported, also for subprocesses

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))


@pytest.fixture(scope="session")
def data_root(tmp_path_factory):
    """A session-wide demo root (demos are reused across tests, as in real use)."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session", autouse=True)
def _results_outside_the_project(tmp_path_factory):
    """Results and demos of a test that names no root land in the session's temporary folder,
    never in the project's results/ or data/ (a command's default roots are the project's)."""
    for env, name in (("MP1BENCH_RESULTS", "results"), ("MP1BENCH_DATA", "default-data")):
        os.environ.setdefault(env, str(tmp_path_factory.mktemp(name)))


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


ROOT = Path(__file__).resolve().parents[1]
PLUGIN_PROJECTS = {
    "fake": ROOT / "tests" / "fixtures" / "fakeplugin",
    "example_policy": ROOT / "examples" / "plugin_policy",
    "example_suite": ROOT / "examples" / "plugin_suite",
}


def write_dist_info(site: Path, project: Path) -> None:
    """Write the dist-info of plugin `project` (its name and entry points, read from its
    pyproject.toml) into `site`: with `site` and `project` on the path, importlib.metadata sees
    the plugin as installed, in this process and in every subprocess, and nothing is installed."""
    meta = tomllib.loads((project / "pyproject.toml").read_text())["project"]
    name = meta["name"].replace("-", "_")
    info = site / f"{name}-{meta['version']}.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {meta['name']}\nVersion: {meta['version']}\n"
    )
    groups = meta.get("entry-points", {})
    text = "".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in points.items()) + "\n"
        for group, points in groups.items()
    )
    (info / "entry_points.txt").write_text(text)


@pytest.fixture(scope="module")
def plugins_on_path(tmp_path_factory):
    """Return use(*names): make the named plugin projects of PLUGIN_PROJECTS importable and
    registered (dist-info in a temporary site folder, on sys.path and PYTHONPATH, so Slurm jobs
    and subprocesses see them too); undone after the module. The user's environment is never
    touched."""
    from mp1bench import registry

    site = tmp_path_factory.mktemp("plugin-site")
    added: list[str] = []
    old_pythonpath = os.environ.get("PYTHONPATH")

    def use(*names: str) -> None:
        for name in names:
            project = PLUGIN_PROJECTS[name]
            write_dist_info(site, project)
            for path in (str(site), str(project)):
                if path not in sys.path:
                    sys.path.insert(0, path)
                    added.append(path)
        os.environ["PYTHONPATH"] = os.pathsep.join(
            [*dict.fromkeys(added), *([old_pythonpath] if old_pythonpath else [])]
        )
        registry.refresh()

    yield use
    for path in added:
        if path in sys.path:
            sys.path.remove(path)
    if old_pythonpath is None:
        os.environ.pop("PYTHONPATH", None)
    else:
        os.environ["PYTHONPATH"] = old_pythonpath
    registry.refresh()


# A profile for the fake plugin suite (tests/fixtures/fakeplugin): tiny training, one thread.
FAKE_TRAIN = {
    "epochs": 2,
    "batch_size": 16,
    "n_demos": 2,
    "num_points": 16,
    "eval_every": 1,
    "eval_episodes": 2,
    "ckpt_every": 1,
    "warmup_steps": 2,
    "num_threads": 1,
}


@pytest.fixture
def fake_profile(tmp_path):
    """Return write(policy="", file="fake.toml", **train) -> the path of a fake-suite profile
    file in tmp_path: FAKE_TRAIN with `train` over it, then `policy` (TOML text of
    [policy.<method>] sections)."""

    def write(policy: str = "", file: str = "fake.toml", **train) -> Path:
        lines = ['description = "fake"', 'deviations = ["fake suite"]', "[train]"]
        lines += [f"{k} = {v}" for k, v in {**FAKE_TRAIN, **train}.items()]
        path = tmp_path / file
        path.write_text("\n".join(lines) + "\n" + policy)
        return path

    return write
