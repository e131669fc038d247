"""The sweep cost model calibrated on finished runs: its arithmetic on hand-made records."""

import json

import pytest

from mp1bench.profiles import resolve
from mp1bench.runner import Job
from mp1bench.runner.cost import calibrate, estimate, step_ratio, time_left
from mp1bench.train.steps import STEP_CODE


def write_run(root, name, method, task, wall_s, steps, evals, step_code=STEP_CODE):
    """Write a finished run's summary and evaluations, whole records as a run writes them
    (step_code None: a record from before the field, trained by the first training step)."""
    run = root / "records" / name
    run.mkdir(parents=True)
    rates = [0.5] * len(evals)
    summary = {
        "run_id": name, "method": method, "task": task, "seed": 0, "profile": "cpu",
        "epochs": len(evals), "steps": steps, "eval_episodes": 2,
        "eval_epochs": list(range(len(evals))), "success_rates": rates, "top5_mean": 0.5,
        "final": 0.5, "best": 0.5, "wall_s": wall_s,
    }  # fmt: skip
    if step_code is not None:
        summary["step_code"] = step_code
    (run / "summary.json").write_text(json.dumps(summary))
    lines = [
        {"epoch": i, "success": [True, False], "success_rate": 0.5, **e}
        for i, e in enumerate(evals)
    ]
    (run / "evals.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))


def test_calibrated_estimate_reproduces_the_records(tmp_path):
    # 100 s in all: 20 s of evaluation over 400 env steps, 80 s for 1000 training steps
    evals = [{"eval_s": 10.0, "steps": [100, 100]}, {"eval_s": 10.0, "steps": [150, 50]}]
    write_run(tmp_path, "a", "mp1", "door-open", 100.0, 1000, evals)
    write_run(tmp_path, "b", "mp1", "old-run", 50.0, 10, [{"eval_s": 1.0}])  # no steps: skipped
    cal = calibrate(tmp_path)
    assert cal.runs == 1
    assert cal.step_s[("mp1", "cpu")] == pytest.approx(0.08)
    assert cal.env_step_s[("mp1", "cpu")] == pytest.approx(0.05)
    assert cal.episode_steps[("mp1", "cpu", "door-open")] == pytest.approx(100.0)
    spec = resolve("mp1", "door-open", 0, "cpu")[0]
    cost = estimate([Job(spec, "main", "default")], cal)
    train = spec.train
    n_steps = (train["epochs"] + 1) * -(-train["n_demos"] * 200 // train["batch_size"])
    episodes = 6 * train["eval_episodes"]  # evaluations at 0, 3, ..., 15
    row = cost["per_method"]["mp1"]
    assert row["train_h"] == pytest.approx(n_steps * 0.08 / 3600)
    assert row["eval_h"] == pytest.approx(episodes * 100 * 0.05 / 3600)
    dp3 = resolve("dp3", "door-open", 0, "cpu")[0]
    assert estimate([Job(dp3, "main", "default")], cal)["uncalibrated"] == ["dp3"]


def test_time_left_counts_the_epochs_and_evaluations_still_to_come(tmp_path):
    evals = [{"eval_s": 10.0, "steps": [100, 100]}, {"eval_s": 10.0, "steps": [150, 50]}]
    write_run(tmp_path, "a", "mp1", "door-open", 100.0, 1000, evals)
    cal = calibrate(tmp_path)
    job = Job(resolve("mp1", "door-open", 0, "cpu")[0], "main", "default")
    whole = estimate([job], cal)["per_method"]["mp1"]
    epochs = job.spec.train["epochs"]  # the last epoch's index
    start = {"epoch": -1, "epochs": epochs, "evals": 0, "expected": 6}
    assert time_left(job, start, cal) == pytest.approx(whole["total_h"])
    half = {"epoch": (epochs + 1) // 2 - 1, "epochs": epochs, "evals": 3, "expected": 6}
    assert time_left(job, half, cal) == pytest.approx(whole["total_h"] / 2)
    end = {"epoch": epochs, "epochs": epochs, "evals": 6, "expected": 6}
    assert time_left(job, end, cal) == 0
    assert time_left(job, {"evals": 0, "expected": 6}, cal) is None  # no epoch trained yet
    dp3 = Job(resolve("dp3", "door-open", 0, "cpu")[0], "main", "default")
    assert time_left(dp3, start, cal) is None  # no finished DP3 run to calibrate on


def test_older_runs_calibrate_at_the_measured_step_ratio_until_current_runs_exist(tmp_path):
    evals = [{"eval_s": 20.0, "steps": [100, 100]}]
    write_run(tmp_path, "old", "mp1", "door-open", 100.0, 1000, evals, step_code=None)
    assert calibrate(tmp_path).step_s[("mp1", "cpu")] == pytest.approx(0.08 * step_ratio("mp1", 1))
    assert step_ratio("mp1", STEP_CODE) == 1.0 and step_ratio("a-plugin", 1) == 1.0
    write_run(tmp_path, "new", "mp1", "door-open", 50.0, 1000, evals)
    cal = calibrate(tmp_path)
    assert cal.runs == 2 and cal.step_s[("mp1", "cpu")] == pytest.approx(0.03)  # the new alone
    assert cal.env_step_s[("mp1", "cpu")] == pytest.approx(40.0 / 400)  # both evaluate alike
