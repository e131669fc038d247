"""Sweeps on a real Slurm cluster (`scripts/local-slurm.sh start` runs a one-node one here):
job arrays through submitit, requeue on a time limit resumed from the checkpoint, `scancel` then
a second sweep, and a failing run among finishing ones. The fake plugin's task suite and tiny
policy keep runs short; results are written under tmp_path (the node is this machine).

Wall time on 2 cores: about 3 minutes in all, of which the requeue test is about 2 (a job with a
2-minute limit has to be signalled and requeued once)."""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mp1bench.files import read_json, read_jsonl
from mp1bench.records.layout import RunDir


def _cluster_up() -> str | None:
    """Return why the Slurm tests cannot run, or None when sbatch answers and a node exists."""
    if not shutil.which("sbatch") or not shutil.which("sinfo"):
        return "no sbatch/sinfo on PATH (start one with scripts/local-slurm.sh start)"
    try:
        version = subprocess.run(["sbatch", "--version"], capture_output=True, timeout=20)
        nodes = subprocess.run(
            ["sinfo", "-h", "-N", "-o", "%N %T"], capture_output=True, text=True, timeout=20
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"Slurm does not answer: {exc}"
    if version.returncode != 0:
        return "sbatch --version failed"
    if nodes.returncode != 0 or not nodes.stdout.strip():
        return "sinfo shows no node (start one with scripts/local-slurm.sh start)"
    return None


_WHY_NOT = _cluster_up()
pytestmark = [
    pytest.mark.slurm,
    pytest.mark.slow,
    pytest.mark.skipif(_WHY_NOT is not None, reason=f"no Slurm cluster: {_WHY_NOT}"),
]
PLUGIN = Path(__file__).parents[1] / "fixtures" / "fakeplugin"

PROFILE = """
description = "fake, on slurm"
deviations = ["fake suite"]
[train]
epochs = {epochs}
batch_size = 256
n_demos = 2
num_points = 16
eval_every = {eval_every}
eval_episodes = 2
ckpt_every = 1
warmup_steps = 2
num_threads = 1
[policy.fake_mlp]
sleep_s = {sleep_s}
"""
# batch_size 256 > the fake data set: one training step (one sleep_s) per epoch


@pytest.fixture(scope="module")
def fake_plugin(plugins_on_path):
    plugins_on_path("fake")


@pytest.fixture
def slurm_jobs():
    """A list the test appends its Slurm job ids to; whatever is left of them is cancelled."""
    ids: list[str] = []
    yield ids
    if ids:
        subprocess.run(["scancel", *ids], capture_output=True, timeout=60)


def setup_files(tmp_path, grids, epochs=4, eval_every=2, sleep_s=0.0):
    prof = tmp_path / "slurmprof.toml"
    prof.write_text(PROFILE.format(epochs=epochs, eval_every=eval_every, sleep_s=sleep_s))
    exp = tmp_path / "exp.toml"
    exp.write_text(f'profile = "{prof}"\n{grids}')
    return exp


def mp1bench(*args, timeout):
    """Run the CLI to the end; return the CompletedProcess (stdout, stderr as text)."""
    env = {**os.environ, "TQDM_DISABLE": "1"}
    return subprocess.run(
        [sys.executable, "-m", "mp1bench", *args],
        env=env,
        text=True,
        capture_output=True,
        timeout=timeout,
    )


def sweep(exp, tmp_path, *extra, jobs, timeout=120):
    out = mp1bench(
        "sweep",
        str(exp),
        "--executor",
        "slurm",
        "--results",
        str(tmp_path / "results"),
        "--data",
        str(tmp_path / "data"),
        *extra,  # no --cpus / --mem-gb: the profile's defaults (1 CPU, 4 GB) must fit the node
        timeout=timeout,
    )
    for found in re.findall(r"\(slurm: ([\d, ]+)\)", out.stdout):
        jobs.extend(found.replace(" ", "").split(","))
    return out


def run_ids(exp):
    from mp1bench.runner import expand

    return [j.spec.run_id for j in expand(str(exp)).jobs]


def squeue(job_id):
    """Return {array task id: state} of a job array's tasks still known to squeue."""
    out = subprocess.run(
        ["squeue", "-h", "-r", "-j", job_id, "-o", "%K %T"],
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout
    return dict(line.split() for line in out.splitlines() if line.strip())


def wait_for(cond, timeout, what):
    deadline = time.time() + timeout
    while not cond():
        if time.time() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.5)


GRID_4 = """
[[grid]]
name = "main"
methods = ["fake_mlp"]
tasks = ["fake-reach", "fake-reach-2"]
seeds = [0, 1]
"""


def test_sweep_is_a_job_array_that_finishes(fake_plugin, tmp_path, slurm_jobs):
    exp = setup_files(tmp_path, GRID_4)
    out = sweep(exp, tmp_path, "--time", "5", "--wait", jobs=slurm_jobs, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "4 to run with the slurm executor" in out.stdout
    assert len(slurm_jobs) == 1  # one array of 4 tasks
    logs = sorted((tmp_path / "results" / "slurm").glob(f"*/{slurm_jobs[0]}_*_log.out"))
    assert len(logs) == 4, logs
    status = mp1bench("status", str(exp), "--results", str(tmp_path / "results"), timeout=120)
    assert status.returncode == 0 and "4 done" in status.stdout, status.stdout
    for rid in run_ids(exp):
        where = read_json(RunDir.of(rid, tmp_path / "results").summary)["where"]
        assert where["slurm_array_job_id"] == slurm_jobs[0]


def test_a_request_no_node_can_hold_is_refused_before_submission(fake_plugin, tmp_path, slurm_jobs):
    exp = setup_files(tmp_path, GRID_4)
    out = sweep(exp, tmp_path, "--cpus", "999", jobs=slurm_jobs)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "offers 999 CPUs" in out.stderr and not slurm_jobs
    out = sweep(exp, tmp_path, "--partition", "nosuch", jobs=slurm_jobs)
    assert out.returncode == 2 and "unknown Slurm partition 'nosuch'" in out.stderr


def test_time_limit_requeues_and_resumes_from_checkpoint(fake_plugin, tmp_path, slurm_jobs):
    """A 2-minute limit with the signal 30 s before it, and 33 epochs of 3 s (about 100 s of
    training): Slurm signals the job (30 to 60 s early: its resolution), the trainer finishes its
    epoch and checkpoints, submitit requeues the job, and the requeued job resumes the run
    (about 2 minutes in all on the one-node cluster)."""
    grid = GRID_4.replace('"fake-reach", "fake-reach-2"', '"fake-reach"').replace("0, 1", "0")
    exp = setup_files(tmp_path, grid, epochs=32, eval_every=8, sleep_s=3.0)
    out = sweep(
        exp,
        tmp_path,
        "--time",
        "2",
        "--signal-delay",
        "30",
        "--wait",
        jobs=slurm_jobs,
        timeout=480,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    (rid,) = run_ids(exp)
    run = RunDir.of(rid, tmp_path / "results")
    assert run.done and not run.error.exists()
    log = next((tmp_path / "results" / "slurm").glob(f"*/{slurm_jobs[0]}_0_log.out")).read_text()
    requeues = log.count("Requeued job")  # submitit appends to one log across requeues
    assert requeues >= 1, log
    assert log.count("Starting with JobEnvironment") == requeues + 1, log
    assert [e["epoch"] for e in read_jsonl(run.evals)] == [0, 8, 16, 24, 32]
    trained = [e["epoch"] for e in read_jsonl(run.train_log)]
    # each allocation checkpointed at the end of the epoch that got the signal and the next one
    # resumed after it: every epoch trained exactly once
    assert trained == list(range(33)), trained


GRID_3 = """
[[grid]]
name = "main"
methods = ["fake_mlp"]
tasks = ["fake-reach"]
seeds = [0, 1]
[[grid]]
name = "slow"
methods = ["fake_mlp"]
tasks = ["fake-reach-2"]
seeds = [0]
variants = [{ name = "slow", overrides = { sleep_s = 2.0 } }]
"""


def test_scancel_then_sweep_again_submits_only_the_missing_run(fake_plugin, tmp_path, slurm_jobs):
    from submitit.core.utils import DelayedSubmission

    exp = setup_files(tmp_path, GRID_3, epochs=6)
    results = tmp_path / "results"
    out = sweep(exp, tmp_path, "--time", "5", jobs=slurm_jobs)
    assert out.returncode == 0 and "3 to run" in out.stdout, out.stdout + out.stderr
    array = slurm_jobs[0]
    folder = next((results / "slurm").iterdir())
    ids = run_ids(exp)
    slow = RunDir.of(ids[2], results)
    task = {  # which array task trains which run: from the pickles submitit sent
        DelayedSubmission.load(p).function.job.spec.run_id: p.name.split("_")[1]
        for p in folder.glob(f"{array}_*_submitted.pkl")
    }[ids[2]]
    wait_for(lambda: slow.train_log.exists(), 120, "the slow run to train an epoch")
    subprocess.run(["scancel", f"{array}_{task}"], check=True, timeout=30)
    wait_for(lambda: not squeue(array), 180, f"array {array} to leave the queue")
    fast = [RunDir.of(i, results) for i in ids[:2]]
    assert all(r.done for r in fast) and not slow.done
    stamps = [r.summary.stat().st_mtime_ns for r in fast]

    again = sweep(exp, tmp_path, "--time", "5", "--wait", jobs=slurm_jobs, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "3 runs, 2 done or running, 1 to run" in again.stdout
    assert "submitted 1 jobs" in again.stdout
    assert slow.done and [r.summary.stat().st_mtime_ns for r in fast] == stamps
    assert [e["epoch"] for e in read_jsonl(slow.evals)] == [0, 2, 4, 6]


GRID_FAIL = GRID_3.replace("sleep_s = 2.0", "fail = true").replace('"slow"', '"fails"')


def test_a_failing_run_leaves_error_json_and_the_others_finish(fake_plugin, tmp_path, slurm_jobs):
    exp = setup_files(tmp_path, GRID_FAIL)
    results = tmp_path / "results"
    out = sweep(exp, tmp_path, "--time", "5", "--wait", jobs=slurm_jobs, timeout=300)
    assert out.returncode == 1, out.stdout + out.stderr  # a run failed
    ids = run_ids(exp)
    assert all(RunDir.of(i, results).done for i in ids[:2])
    failed = RunDir.of(ids[2], results)
    assert not failed.done
    err = read_json(failed.error)
    assert "fake_mlp asked to fail" in err["error"]
    assert err["where"]["slurm_array_job_id"] == slurm_jobs[0]
    assert "2 done, 1 failed" in out.stdout
