"""Sweeps of a fake task suite and a tiny policy, registered through entry points exactly as a
third-party plugin: 12 runs, SIGKILL part-way and resume, and submitit's local cluster."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mp1bench.files import read_jsonl
from mp1bench.records.layout import RunDir

pytestmark = pytest.mark.slow
PLUGIN = Path(__file__).parents[1] / "fixtures" / "fakeplugin"

EXPERIMENT = """
profile = "{profile}"
[[grid]]
name = "main"
methods = ["fake_mlp"]
tasks = ["fake-reach", "fake-reach-2"]
seeds = [0, 1, 2]
variants = [{{ name = "h32" }}, {{ name = "h16", overrides = {{ hidden = 16 }} }}]
"""


@pytest.fixture(scope="module")
def fake_plugin(plugins_on_path):
    plugins_on_path("fake")


def cli(*args, env=None, **kw):
    env = {**os.environ, "TQDM_DISABLE": "1", **(env or {})}
    return subprocess.Popen(
        [sys.executable, "-m", "mp1bench", *args],
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        **kw,
    )


def run_ids(exp_file):
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            (
                "import sys; from mp1bench.runner import expand;"
                f"print(' '.join(j.spec.run_id for j in expand({str(exp_file)!r}).jobs))"
            ),
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return out


def setup_files(tmp_path, fake_profile):
    prof = fake_profile("[policy.fake_mlp]\nsleep_s = 0.02\n", "fakeprof.toml", epochs=4,
                        eval_every=2)  # fmt: skip
    exp = tmp_path / "fake.toml"
    exp.write_text(EXPERIMENT.format(profile=prof))
    return exp


def test_sweep_of_12_runs_survives_sigkill(fake_plugin, tmp_path, fake_profile):
    exp = setup_files(tmp_path, fake_profile)
    results, data = tmp_path / "results", tmp_path / "data"
    args = ["sweep", str(exp), "--results", str(results), "--data", str(data)]
    ids = run_ids(exp)
    assert len(ids) == 12 and len(set(ids)) == 12
    runs = [RunDir.of(i, results) for i in ids]
    proc = cli(*args)
    deadline = time.time() + 120
    while sum(r.done for r in runs) < 3 and time.time() < deadline:
        time.sleep(0.02)
    while not any(r.ckpt.exists() and not r.done for r in runs) and time.time() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = {r.path.name: r.summary.stat().st_mtime_ns for r in runs if r.done}
    partial = [r for r in runs if not r.done and r.ckpt.exists()]
    assert 3 <= len(finished) < 12 and partial
    import torch

    ckpt_epoch = {r.path.name: torch.load(r.ckpt, weights_only=True)["epoch"] for r in partial}
    proc = cli(*args)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert all(r.done for r in runs)
    for name, stamp in finished.items():  # no finished run trained again
        assert RunDir.of(name, results).summary.stat().st_mtime_ns == stamp
    for r in runs:
        assert [e["epoch"] for e in read_jsonl(r.evals)] == [0, 2, 4]
    for r in partial:  # resumed from its checkpoint: epochs up to it trained once
        trained = [e["epoch"] for e in read_jsonl(r.train_log)]
        assert all(trained.count(e) == 1 for e in range(ckpt_epoch[r.path.name] + 1))
    status = cli("status", str(exp), "--results", str(results))
    out, _ = status.communicate(timeout=120)
    assert "12 done" in out


def test_sweep_through_submitit_local_cluster(fake_plugin, tmp_path, fake_profile):
    exp = setup_files(tmp_path, fake_profile)
    results, data = tmp_path / "results", tmp_path / "data"
    proc = cli(
        "sweep",
        str(exp),
        "--executor",
        "submitit-local",
        "--results",
        str(results),
        "--data",
        str(data),
        "--tasks",
        "fake-reach",
        "--seeds",
        "0,1",
    )
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "4 done" in out
    summaries = [json.loads(p.read_text()) for p in results.glob("records/*/summary.json")]
    assert len(summaries) == 4 and {s["task"] for s in summaries} == {"fake-reach"}
