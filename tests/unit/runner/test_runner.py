"""Experiment files expand to the right specs; locks are exclusive and never stale."""

import re
import signal
import subprocess
import sys
import textwrap

import pytest

from mp1bench.errors import UserError
from mp1bench.records.lock import RunBusy, is_locked, run_lock
from mp1bench.runner import expand, experiment_names


def test_table1_expands_to_444_runs():
    exp = expand("table1")
    assert exp.profile == "paper"
    train = [j for j in exp.jobs if not j.runtime]
    assert len(train) == 37 * 4 * 3 == 444
    assert len({j.spec.run_id for j in train}) == len(train)
    variants = [j for j in exp.jobs if j.runtime]  # NFE (MP1, FlowPolicy) and DDIM (DP3)
    assert len(variants) == 37 * 3 * (2 * 4 + 4)
    assert {j.spec.run_id for j in variants} <= {j.spec.run_id for j in train}
    assert exp.missing_tasks == []
    adroit = [j for j in train if j.spec.task.startswith("adroit-")]
    assert len(adroit) == 3 * 4 * 3 and all(j.spec.train["epochs"] == 3000 for j in adroit)


def test_dry_run_of_table1_lists_444_runs(capsys):
    from mp1bench.cli import main

    assert main(["sweep", "table1", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "table1 [paper profile]: 444 runs and 1332 inference-only variants" in out


def test_filters():
    exp = expand("table1", tasks=["door-open"], methods=["mp1", "dp3"], seeds=[1])
    train = [j for j in exp.jobs if not j.runtime]
    assert sorted((j.spec.method, j.spec.task, j.spec.seed) for j in train) == [
        ("dp3", "door-open", 1),
        ("mp1", "door-open", 1),
    ]


def test_inference_only_ablations_reuse_table1_runs():
    table1 = {j.spec.run_id for j in expand("table1", methods=["mp1"]).jobs}
    nfe = [j for j in expand("ablations", methods=["mp1"]).jobs if j.group == "nfe"]
    assert nfe and all(j.runtime for j in nfe)
    assert {j.spec.run_id for j in nfe} <= table1  # re-evaluations, never new trainings


def test_training_ablations_are_distinct_runs():
    jobs = [j for j in expand("ablations").jobs if j.group == "flow_ratio"]
    assert {j.variant for j in jobs} == {
        f"share_r_eq_t={v}" for v in ("0", "0.25", "0.5", "0.75", "1")
    }
    assert len({j.spec.run_id for j in jobs}) == len(jobs) == 5 * 5 * 3


def test_every_builtin_experiment_expands():
    for name in experiment_names():
        jobs = expand(name).jobs
        assert jobs, name
        cells = [(j.group, j.variant, j.spec.method, j.spec.task, j.spec.seed) for j in jobs]
        assert len(set(cells)) == len(cells), name  # every grid cell once


def test_unknown_experiment():
    with pytest.raises(UserError, match="unknown experiment"):
        expand("tabel1")


def test_lock_is_exclusive(tmp_path):
    with run_lock(tmp_path):
        assert is_locked(tmp_path)
        with pytest.raises(RunBusy), run_lock(tmp_path):
            pass
    assert not is_locked(tmp_path)


def test_lock_of_a_killed_process_is_not_stale(tmp_path):
    code = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from mp1bench.records.lock import run_lock
        with run_lock(Path({str(tmp_path)!r})):
            print("locked", flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    assert is_locked(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not is_locked(tmp_path)
    with run_lock(tmp_path):
        pass


def test_slurm_request_checked_against_the_partition():
    from mp1bench.errors import UserError
    from mp1bench.runner.slurm import SlurmOptions, check_request, parse_sinfo

    nodes = parse_sinfo(
        "debug*|2|22000|(null)|infinite\ngpu|16|128000|gpu:a100:4(S:0-1)|2-00:00:00\n"
    )
    assert [(n.partition, n.default, n.cpus, n.gpus, n.max_min) for n in nodes] == [
        ("debug", True, 2, 0, float("inf")),
        ("gpu", False, 16, 4, 2880.0),
    ]
    check_request(SlurmOptions(cpus=1, mem_gb=4), nodes)  # the cpu profile's default fits
    check_request(SlurmOptions(partition="gpu", cpus=8, gpus=4, time_min=600), nodes)
    for opts, words in [
        (SlurmOptions(cpus=4), "offers 4 CPUs (at most 2)"),
        (SlurmOptions(cpus=1, mem_gb=44), "GB of memory"),
        (SlurmOptions(gpus=1), "offers 1 GPUs"),
        (SlurmOptions(partition="gpu", time_min=3000), "3000 minutes (at most 2880)"),
        (SlurmOptions(partition="gpus"), "Did you mean 'gpu'?"),
    ]:
        with pytest.raises(UserError, match=re.escape(words)):
            check_request(opts, nodes)
    check_request(SlurmOptions(cpus=64), [])  # nothing known: Slurm judges
