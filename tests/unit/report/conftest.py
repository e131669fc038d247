"""Fake run records for the report tests: every file a finished run (or an inference-only
re-evaluation) leaves, with success rates drawn from a hash of the run, so that tables and
figures are built from the real record layout without training."""

import json
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest

from mp1bench.runner import expand

EXPERIMENT = """
profile = "smoke"
notes = ["a test store of fake runs"]

[[grid]]
name = "main"
methods = ["mp1", "dp3"]
tasks = ["door-open", "button-press"]
seeds = [0, 1]

[[grid]]
name = "nfe"
methods = ["mp1"]
tasks = ["door-open", "button-press"]
seeds = [0, 1]
variants = [{ name = "nfe=1", runtime = { nfe = 1 } }, { name = "nfe=2", runtime = { nfe = 2 } }]

[[grid]]
name = "demos"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "n_demos=2", overrides = { n_demos = 2 } },
            { name = "n_demos=5", overrides = { n_demos = 5 } }]

[[grid]]
name = "dispersive"
methods = ["mp1"]
tasks = ["adroit-pen", "door-open"]
seeds = [0]
variants = [{ name = "on" }, { name = "off", overrides = { dispersive = false } }]

[[grid]]
name = "flow_ratio"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "share_r_eq_t=0", overrides = { share_r_equals_t = 0.0 } },
            { name = "share_r_eq_t=1", overrides = { share_r_equals_t = 1.0 } }]

[[grid]]
name = "cfg_form"
methods = ["mp1"]
tasks = ["door-open"]
seeds = [0]
variants = [{ name = "released" },
            { name = "learned_null", overrides = { cfg_form = "learned_null" } }]
"""
MISSING = ("dp3", "button-press", 1)


def fake_rate(*key) -> float:
    return (zlib.crc32(repr(key).encode()) % 5) / 4  # 0, 0.25, ..., 1 over 4 episodes


def write_run(results, job) -> None:
    run = results / "records" / job.spec.run_id
    s = job.spec
    if job.runtime:
        rate = fake_rate(s.run_id, job.variant)
        (run / "evals").mkdir(parents=True, exist_ok=True)
        rec = {
            "success": [i < rate * 4 for i in range(4)],
            "success_rate": rate,
            "infer_ms_median": 3.0 + len(job.variant),
            "nfe": int(job.variant[-1]),
            "epoch": 2,
        }
        (run / "evals" / f"{job.variant}.jsonl").write_text(json.dumps(rec) + "\n")
        return
    if run.exists():
        return
    run.mkdir(parents=True)
    spec = {
        "method": s.method,
        "task": s.task,
        "seed": s.seed,
        "profile": s.profile,
        "policy": dict(s.policy),
        "train": dict(s.train),
    }
    (run / "spec.json").write_text(json.dumps({"run_id": s.run_id, "spec": spec}))
    rates = [fake_rate(s.run_id, e) for e in range(3)]
    ms = 20.0 if s.method == "dp3" else 4.0
    with open(run / "evals.jsonl", "w") as f:
        for e, r in enumerate(rates):
            f.write(
                json.dumps(
                    {
                        "epoch": e,
                        "step": 10 * e,
                        "success_rate": r,
                        "success": [i < r * 4 for i in range(4)],
                        "infer_ms_median": ms,
                        "nfe": 10 if s.method == "dp3" else 1,
                        # a run that saved rollout videos (eval_video=1) at its last evaluation
                        **({"videos": ["videos/epoch2_s1.gif"]} if e == 2 and s.seed == 0 else {}),
                    }
                )
                + "\n"
            )
    summary = {  # what a finished run's summary.json holds (records.Summary)
        "run_id": s.run_id,
        "steps": 30,
        "top5_mean": sum(rates) / len(rates),
        "final": rates[-1],
        "best": max(rates),
        "method": s.method,
        "task": s.task,
        "seed": s.seed,
        "profile": s.profile,
        "epochs": 2,
        "eval_episodes": 4,
        "eval_epochs": [0, 1, 2],
        "success_rates": rates,
        "infer_ms_median": ms,
        "nfe": 10 if s.method == "dp3" else 1,
        "n_params": 1000,
        "profile_deviations": ["test"],
    }
    (run / "summary.json").write_text(json.dumps(summary))


def write_fake_runs(exp: Path, results: Path, keep: Callable = lambda job: True) -> None:
    """Write the records of every job of experiment file `exp` that `keep(job)` accepts (base
    runs before their re-evaluations)."""
    for job in sorted(expand(str(exp)).jobs, key=lambda j: bool(j.runtime)):
        if keep(job):
            write_run(results, job)


@pytest.fixture(scope="session")
def fake_runs():
    """Return write_fake_runs(experiment file, results root, keep=lambda job: True)."""
    return write_fake_runs


@pytest.fixture(scope="session")
def store(tmp_path_factory):
    """Return (experiment file, results root, report folder) of a tiny store of fake runs:
    two methods x two tasks x two seeds and every ablation group, one cell never run."""
    tmp = tmp_path_factory.mktemp("report")
    exp = tmp / "tiny.toml"
    exp.write_text(EXPERIMENT)
    results = tmp / "results"

    def keep(job) -> bool:
        key = (job.spec.method, job.spec.task, job.spec.seed)
        return key != MISSING and job.spec.task != "adroit-pen"  # adroit-pen: never run

    write_fake_runs(exp, results, keep)
    return exp, results, tmp / "report"
