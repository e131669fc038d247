"""A run's records cannot lie: a folder or line of another run is refused, a garbled line is
a corrupt record (a torn last one is redone), a bad summary fails only its own run, stale
temporary files are cleaned, and a runtime NFE never reaches a run's own evaluations."""

from __future__ import annotations

import json
import shutil

import pytest

from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.grid import expand
from mp1bench.profiles import resolve
from mp1bench.records import RunRecords
from mp1bench.runner.status import job_state
from mp1bench.train import Trainer

MP1_TINY = """[policy.mp1]
down_dims = [8, 16]
time_embed_dim = 8
point_dim = 8
state_sizes = [8, 8]
"""


EXPERIMENT = """
profile = "{profile}"
[[grid]]
name = "main"
methods = ["fake_mlp", "hand_mlp"]
tasks = ["fake-reach"]
seeds = [0]
"""


@pytest.fixture
def setup(plugin_entry_points, tmp_path, fake_profile):
    plugin_entry_points("mp1bench.policies", "fake_mlp", "mp1bench_fake:FakeMLPPolicy")
    plugin_entry_points("mp1bench.policies", "hand_mlp", "mp1bench_fake.hand:HandMLP")
    plugin_entry_points("mp1bench.tasks", "fake", "mp1bench_fake:SUITE")
    prof = fake_profile(MP1_TINY)
    exp = tmp_path / "exp.toml"
    exp.write_text(EXPERIMENT.format(profile=prof))
    root, data = tmp_path / "results", tmp_path / "data"
    fake, hand = (resolve(m, "fake-reach", 0, str(prof))[0] for m in ("fake_mlp", "hand_mlp"))
    Trainer(fake, root, data, progress=False)()
    return exp, prof, root, data, fake, hand


def _states(exp, root):
    return {j.spec.method: job_state(j, root) for j in expand(str(exp)).jobs}


def test_a_folder_copied_from_another_run_is_refused(setup):
    exp, _, root, _, fake, hand = setup
    src, dst = RunRecords.of(fake.run_id, root), RunRecords.of(hand.run_id, root)
    shutil.copytree(src.dir.path, dst.dir.path)
    with pytest.raises(UserError, match=f"holds run {fake.run_id}'s records"):
        dst.summary()
    state = _states(exp, root)["hand_mlp"]
    assert state["state"] == "failed" and fake.run_id in state["error"]
    assert _states(exp, root)["fake_mlp"]["state"] == "done"


def test_a_garbled_line_is_corrupt_and_a_torn_last_line_is_redone(setup):
    _, _, root, _, fake, _ = setup
    records = RunRecords.of(fake.run_id, root)
    lines = records.dir.evals.read_text().splitlines()
    records.dir.evals.write_text("\n".join([lines[0], lines[1][:20], *lines[2:]]) + "\n")
    with pytest.raises(UserError, match="line 2 is garbled"):
        records.evaluations()
    records.dir.evals.write_text("\n".join([*lines[:2], lines[2][:20]]))
    assert [e.epoch for e in records.evaluations()] == [0, 1]
    assert records.state(fake)["missing"] == [2]  # finished, but not whole: never scored


def test_a_line_of_another_run_is_refused(setup):
    _, _, root, _, fake, _ = setup
    records = RunRecords.of(fake.run_id, root)
    first = json.loads(records.dir.evals.read_text().splitlines()[0])
    with records.dir.evals.open("a") as f:
        f.write(json.dumps({**first, "epoch": 9, "run_id": "0123456789ab"}) + "\n")
    with pytest.raises(UserError, match="0123456789ab's"):
        records.evaluations()


@pytest.mark.parametrize("bad", ['{"run_id": 1}', "[]", '"done"'])
def test_a_bad_summary_fails_only_its_own_run(setup, bad, capsys):
    exp, _, root, data, fake, hand = setup
    Trainer(hand, root, data, progress=False)()
    RunRecords.of(fake.run_id, root).dir.summary.write_text(bad)
    states = _states(exp, root)
    assert states["fake_mlp"]["state"] == "failed" and states["hand_mlp"]["state"] == "done"
    assert main(["status", str(exp), "--results", str(root)]) == 0
    assert main(["sweep", str(exp), "--results", str(root), "--dry-run"]) == 0


def test_temporaries_a_killed_write_left_are_cleaned_when_a_run_starts(setup):
    _, _, root, data, _, hand = setup
    records = RunRecords.of(hand.run_id, root)
    records.dir.path.mkdir(parents=True)
    stale = records.dir.path / ".evals.jsonl.abc.tmp"
    stale.write_text("half")
    Trainer(hand, root, data, progress=False)()
    assert not stale.exists()


def test_a_runtime_nfe_never_reaches_the_runs_own_evaluations(setup):
    _, prof, root, data, _, _ = setup
    spec = resolve("mp1", "fake-reach", 0, str(prof))[0]
    Trainer(spec, root, data, runtime=["nfe=2"], progress=False)()
    evals = RunRecords.of(spec.run_id, root).evaluations()
    assert [e.nfe for e in evals] == [1, 1, 1]


def test_a_refused_demo_store_leaves_no_run_files(setup, monkeypatch):
    from mp1bench.train import trainer

    _, _, root, data, _, hand = setup

    def refused(*args, **kwargs):
        raise UserError("demo store x: 64 points per cloud, the run needs 16")

    monkeypatch.setattr(trainer, "generate_demos", refused)
    with pytest.raises(UserError, match="points per cloud"):
        Trainer(hand, root, data, progress=False)()
    assert not RunRecords.of(hand.run_id, root).dir.path.exists()


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_a_smoke_runs_records_are_ignored_by_git_and_a_cpu_runs_are_not(tmp_path):
    import subprocess

    from mp1bench.profiles import load_profile

    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    for profile in ("smoke", "cpu"):
        spec = resolve("mp1", "door-open", 0, profile)[0]
        records = RunRecords.of(spec.run_id, tmp_path / "results")
        records.write_spec(spec, scratch=load_profile(profile).scratch)  # as the trainer does
        ignored = subprocess.run(
            ["git", "check-ignore", "-q", str(records.dir.spec)], cwd=tmp_path, check=False
        )
        assert (ignored.returncode == 0) == (profile == "smoke"), profile
