"""A local sweep on real envs: a failing run leaves error.json without stopping the sweep, and
a second sweep redoes only what is not finished."""

import pytest

from mp1bench.cli import main
from mp1bench.records.layout import RunDir
from mp1bench.runner import expand
from mp1bench.train import Trainer

pytestmark = pytest.mark.slow

EXPERIMENT = """
profile = "smoke"
[[grid]]
name = "main"
methods = ["mp1"]
tasks = ["reach"]
seeds = [0, 1]
"""


def test_sweep_survives_a_failure_and_resumes(tmp_path, data_root, monkeypatch, capsys):
    exp_file = tmp_path / "two.toml"
    exp_file.write_text(EXPERIMENT)
    results = tmp_path / "results"
    args = [str(exp_file), "--results", str(results), "--data", str(data_root)]
    original = Trainer._train

    def failing(self):
        if self.spec.seed == 1:
            raise RuntimeError("injected failure")
        return original(self)

    monkeypatch.setattr(Trainer, "_train", failing)
    assert main(["sweep", *args]) == 1
    jobs = {j.spec.seed: RunDir.of(j.spec.run_id, results) for j in expand(str(exp_file)).jobs}
    assert jobs[0].done and not jobs[1].done
    assert "injected failure" in jobs[1].error.read_text()
    out = capsys.readouterr().out
    assert "1 done" in out and "1 failed" in out

    finished = jobs[0].summary.stat().st_mtime_ns
    monkeypatch.setattr(Trainer, "_train", original)
    assert main(["sweep", *args]) == 0
    assert "1 done or running, 1 to run" in capsys.readouterr().out
    assert jobs[0].summary.stat().st_mtime_ns == finished  # not redone
    assert jobs[1].done and not jobs[1].error.exists()
    assert main(["status", *args]) == 0
    assert "2 done" in capsys.readouterr().out
