"""The path a user with GPUs takes, without a GPU: Slurm asks for one GPU per full-scale run,
in-run variants are no jobs of their own, the time limit comes from the cost model, and a
full-scale run never falls back to the CPU unasked."""

import os
import re

import pytest
import torch

from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.runner import expand
from mp1bench.runner.cost import MARGIN, SETUP_MIN, describe, time_limit
from mp1bench.runner.slurm import default_resources
from mp1bench.runner.status import pending, split_in_run
from mp1bench.train.steps import training_device


def jobs(profile, methods=("mp1",)):
    return expand("table1", ["door-open"], list(methods), [0], profile).jobs


def test_a_full_scale_profile_asks_for_one_gpu_per_run():
    assert default_resources(jobs("paper"))[2] == 1
    assert default_resources(jobs("released"))[2] == 1
    assert default_resources(jobs("cpu")) == (1, 4.0, 0)


def test_a_full_scale_run_never_trains_on_the_cpu_unasked(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    paper = jobs("paper")[0].spec
    with pytest.raises(UserError, match="profile paper is full scale.*give device=cpu") as err:
        training_device(paper, "auto")
    assert "\n" not in str(err.value)
    assert training_device(paper, "cpu").type == "cpu"
    assert training_device(jobs("cpu")[0].spec, "auto").type == "cpu"
    bf16 = expand("smoke", None, None, None, "smoke").jobs[0].spec
    bf16 = type(bf16)(**{**bf16.__dict__, "train": {**bf16.train, "precision": "bf16"}})
    assert training_device(bf16, "auto").type == "cpu"  # bf16 autocast runs on a CPU
    tf32 = type(bf16)(**{**bf16.__dict__, "train": {**bf16.train, "precision": "tf32"}})
    with pytest.raises(UserError, match="precision=tf32 needs a CUDA device") as err:
        training_device(tf32, "auto")
    assert "\n" not in str(err.value)


def test_a_paper_sweep_on_this_cpu_machine_is_refused_before_any_run(tmp_path, capsys):
    args = ["sweep", "table1", "--profile", "paper", "--tasks", "door-open", "--seeds", "0"]
    assert main([*args, "--methods", "mp1", "--results", str(tmp_path)]) == 2
    assert "profile paper is full scale" in capsys.readouterr().err
    assert not (tmp_path / "records").exists()


def test_variants_a_run_evaluates_are_no_jobs_of_their_own(tmp_path):
    grid = jobs("paper", ("mp1", "dp3"))
    submit, in_run = split_in_run(pending(grid, tmp_path), tmp_path, grid)
    assert [j.runtime for j in submit] == [(), ()]
    assert len(in_run) == 8 and all(j.runtime for j in in_run)
    assert split_in_run(pending(grid, tmp_path), tmp_path) == (submit, in_run)  # re-expanded
    # a finished run (no training job left) whose variant records are missing: each variant
    # is a job of its own
    left = [j for j in grid if j.runtime and j.spec.run_id == grid[0].spec.run_id]
    assert len(left) == 4
    assert split_in_run(left, tmp_path, grid) == (left, [])


def test_the_time_limit_comes_from_gpu_timings_only(tmp_path, monkeypatch):
    from mp1bench.runner import cost

    asked = []

    def calibrate(results, device=None):  # finished runs here: paper ones on a GPU, if asked
        asked.append(device)
        gpu = cost.Calibration({("mp1", "paper"): 3.6e-3}, {("mp1", "paper"): 0.0}, {}, 1)
        return gpu if device == "cuda" and calibrated else cost.Calibration()

    monkeypatch.setattr(cost, "calibrate", calibrate)
    todo = jobs("paper")[:1]
    calibrated = False
    minutes, why = time_limit(todo, tmp_path)
    assert minutes is None and "no timings for the paper profile" in why
    assert "no GPU timings for the paper profile" in describe("paper", todo, tmp_path)
    assert set(asked) == {"cuda"}  # a paper run timed on a CPU calibrates nothing
    calibrated = True
    train = todo[0].spec.train
    steps = (train["epochs"] + 1) * -(-train["n_demos"] * 200 // train["batch_size"])
    minutes, why = time_limit(todo, tmp_path)
    assert minutes == -(-(steps * 3.6e-3 / 60) * MARGIN // 1) + SETUP_MIN
    assert "1 finished runs here on a GPU" in why
    assert "GPU hours, calibrated on 1 finished runs" in describe("paper", todo, tmp_path)
    dp3 = jobs("paper", ("dp3",))[:1]  # a method not timed yet: no limit made up for it
    assert time_limit(todo + dp3, tmp_path) == (None, "no timings of dp3 at the paper profile yet")


def test_dry_run_of_a_paper_sweep_on_slurm(tmp_path, capsys):
    args = ["sweep", "table1", "--profile", "paper", "--tasks", "door-open", "--seeds", "0"]
    assert main([*args, "--executor", "slurm", "--dry-run", "--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "4 runs and 0 variants to run" in out
    assert "12 variants are evaluated by their runs right after training" in out
    assert re.search(r"slurm: one array task per run: 1 GPU, .* time limit 600 min", out)
    assert "no GPU timings for the paper profile" in out


def test_the_sbatch_file_of_a_paper_sweep_asks_for_a_gpu(tmp_path, monkeypatch, capsys):
    bin_dir = tmp_path / "bin"  # a fake Slurm: a GPU partition; sbatch keeps its file
    bin_dir.mkdir()
    for name, body in [
        ("srun", "exit 0"),
        ("sinfo", "echo 'gpu*|16|128000|gpu:h100:8|infinite'"),  # not the machine's own Slurm
        ("sbatch", 'cp "$1" "$(dirname "$0")/submitted.sh"\necho "Submitted batch job 42"'),
    ]:
        (bin_dir / name).write_text(f"#!/bin/sh\n{body}\n")
        (bin_dir / name).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    args = ["sweep", "table1", "--profile", "paper", "--tasks", "door-open", "--seeds", "0"]
    assert main([*args, "--methods", "mp1", "--executor", "slurm", "--results", str(tmp_path)]) == 0
    assert "submitted 1 jobs" in capsys.readouterr().out
    text = (bin_dir / "submitted.sh").read_text()
    assert "#SBATCH --gpus-per-node=1" in text
    assert "#SBATCH --time=600" in text
    assert "--array" not in text  # one job, the run alone: its 4 variants are evaluated in it
