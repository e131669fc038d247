"""Every bad input is refused in one line with exit status 2, no traceback and nothing written:
a table of command lines, profile and experiment files, plus bad demo stores and bad records."""

import json

import numpy as np
import pytest
import torch

from mp1bench.cli import main
from mp1bench.data.demos import demo_path
from mp1bench.data.store import write_store
from mp1bench.profiles import resolve
from mp1bench.records import RunRecords
from mp1bench.records.layout import RunDir
from mp1bench.runner import Job
from mp1bench.runner.status import job_state

pytestmark = pytest.mark.slow

GRID = '[[grid]]\nmethods = ["mp1"]\ntasks = ["reach"]\nseeds = [0]\n'
FILES = {
    "down_dimz.toml": "[policy.all]\ndown_dimz = [16, 32, 64]\n",
    "trian.toml": "[trian]\nlr = 1\n",
    "mp11.toml": "[policy.mp11]\nnfe = 1\n",
    "bad_suite.toml": "[suite.metawrld.train]\nepochs = 1\n",
    "broken.toml": "[train\nlr = 1\n",
    "profle.toml": 'profle = "cpu"\n' + GRID,
    "overides.toml": GRID + "overides = { lr = 1 }\n",
    "method.toml": GRID.replace("methods", "method"),
    "seeds0.toml": GRID.replace("seeds = [0]", "seeds = 0"),
    "seedneg.toml": GRID.replace("seeds = [0]", "seeds = [-1]"),
    "nfe_abc.toml": GRID + 'variants = [{ name = "a", runtime = { nfe = "abc" } }]\n',
    "rt_unknown.toml": GRID + 'variants = [{ name = "a", runtime = { nfee = 2 } }]\n',
    "rt_train.toml": GRID + 'variants = [{ name = "a", runtime = { lr = 2 } }]\n',
    "variant_key.toml": GRID + 'variants = [{ name = "a", overides = { lr = 2 } }]\n',
    "bad_override.toml": GRID + 'variants = [{ name = "a", overrides = { lr = -2 } }]\n',
    "no_methods.toml": GRID.replace('methods = ["mp1"]', "methods = []"),
    "no_seeds.toml": GRID.replace("seeds = [0]", "seeds = []"),
}

TRAIN = ["train", "mp1", "reach", "--profile", "smoke"]
SWEEP = ["sweep", "smoke", "--dry-run"]
CASES = {
    "scope honoured: policy.lr": [*TRAIN, "policy.lr=1"],
    "unknown train.key": [*TRAIN, "train.nosuch=1"],
    "unknown bare key": [*TRAIN, "nosuchkey=1"],
    "no '='": [*TRAIN, "lr"],
    "wrong type": [*TRAIN, "epochs=abc"],
    "negative seed": [*TRAIN, "--seed", "-1"],
    "lr < 0": [*TRAIN, "lr=-1"],
    "lr = 0": [*TRAIN, "lr=0"],
    "weight_decay < 0": [*TRAIN, "weight_decay=-1"],
    "eval_episodes = 0": [*TRAIN, "eval_episodes=0"],
    "eval_every = 0": [*TRAIN, "eval_every=0"],
    "ckpt_every = 0": [*TRAIN, "ckpt_every=0"],
    "ema_max = 2": [*TRAIN, "ema_max=2"],
    "betas >= 1": [*TRAIN, "betas=[0.9,1.5]"],
    "empty down_dims": [*TRAIN, "down_dims=[]"],
    "down_dims vs GroupNorm": [*TRAIN, "down_dims=[10,20]"],
    "time_combine": [*TRAIN, "time_combine=bogus"],
    "share_r_equals_t > 1": [*TRAIN, "share_r_equals_t=2"],
    "nfe = 0": [*TRAIN, "nfe=0"],
    "ddim_steps = 0": ["train", "dp3", "reach", "--profile", "smoke", "ddim_steps=0"],
    "unknown task": ["train", "mp1", "door-opn", "--profile", "smoke"],
    "unknown method": ["train", "mp2", "reach", "--profile", "smoke"],
    "unknown profile": ["train", "mp1", "reach", "--profile", "cpux"],
    "profile down_dimz": ["train", "mp1", "reach", "--profile", "{down_dimz.toml}"],
    "profile [trian]": ["train", "mp1", "reach", "--profile", "{trian.toml}"],
    "profile [policy.mp11]": ["train", "mp1", "reach", "--profile", "{mp11.toml}"],
    "profile unknown suite": ["train", "mp1", "reach", "--profile", "{bad_suite.toml}"],
    "profile not TOML": ["train", "mp1", "reach", "--profile", "{broken.toml}"],
    "profile is a folder": ["train", "mp1", "reach", "--profile", "{folder.toml}"],
    "experiment profle": ["sweep", "{profle.toml}", "--dry-run"],
    "experiment overides": ["sweep", "{overides.toml}", "--dry-run"],
    "grid method": ["sweep", "{method.toml}", "--dry-run"],
    "seeds = 0": ["sweep", "{seeds0.toml}", "--dry-run"],
    "seeds = [-1]": ["sweep", "{seedneg.toml}", "--dry-run"],
    "experiment is a folder": ["sweep", "{folder.toml}", "--dry-run"],
    "runtime nfe = abc": ["sweep", "{nfe_abc.toml}", "--dry-run"],
    "runtime unknown key": ["sweep", "{rt_unknown.toml}", "--dry-run"],
    "runtime that trains": ["sweep", "{rt_train.toml}", "--dry-run"],
    "variant key typo": ["sweep", "{variant_key.toml}", "--dry-run"],
    "variant override value": ["sweep", "{bad_override.toml}", "--dry-run"],
    "unknown experiment": ["sweep", "tabel1", "--dry-run"],
    "--seeds abc": [*SWEEP, "--seeds", "abc"],
    "--seeds -1": [*SWEEP, "--seeds", "-1"],
    "--methods mp2": [*SWEEP, "--methods", "mp2"],
    "--tasks nosuch": [*SWEEP, "--tasks", "nosuch"],
    "filter matching nothing": [*SWEEP, "--seeds", "7"],
    "status unknown experiment": ["status", "tabel1"],
    "report unknown experiment": ["report", "tabel1"],
    "config unknown method": ["config", "mp2"],
    "demos unknown task": ["demos", "door-opn"],
    "demos n = 0": ["demos", "reach", "--n", "0"],
    "show unknown task": ["show", "door-opn"],
    "tasks check unknown task": ["tasks", "check", "door-opn"],
    "latency unknown method": ["latency", "--methods", "mp2"],
    "unknown command": ["trian", "mp1", "reach"],
    "unknown option": [*TRAIN, "--sed", "1"],
    "results under a file": [*TRAIN, "--results", "{a_file}/results"],
    "methods = []": ["sweep", "{no_methods.toml}", "--dry-run"],
    "seeds = []": ["sweep", "{no_seeds.toml}", "--dry-run"],
    "--gpus on a local sweep": [*SWEEP, "--gpus", "2"],
    "--gpus -1": [*SWEEP, "--gpus", "-1", "--executor", "slurm"],
    "--gpus on a debug sweep": ["sweep", "smoke", "--executor", "debug", "--gpus", "1"],
    **(
        {}
        if torch.cuda.is_available()
        else {"latency --device cuda, no CUDA": ["latency", "--methods", "mp1", "--device", "cuda"]}
    ),
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("inputs")
    for name, text in FILES.items():
        (root / name).write_text(text)
    (root / "folder.toml").mkdir()
    (root / "a_file").write_text("not a folder\n")
    return root


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_input_one_line_exit_2_nothing_written(case, files, tmp_path, capsys):
    args = list(CASES[case])
    for name in [*FILES, "folder.toml", "a_file"]:  # "{file}" names a file of the fixture
        args = [a.replace("{" + name + "}", str(files / name)) for a in args]
    if args[0] in ("train", "sweep", "status", "report", "demos"):
        args += ["--results", str(tmp_path / "results")] if "--results" not in args else []
        args += ["--data", str(tmp_path / "data")] if args[0] != "report" else []
    if args[0] in ("status", "report") and "--data" in args:
        i = args.index("--data")
        del args[i : i + 2]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, (case, err)
    assert err.count("\n") == 1 and err.startswith("mp1bench: error: "), err
    assert "Traceback" not in err
    assert not (tmp_path / "results").exists() and not (tmp_path / "data").exists()


def test_the_table_covers_at_least_40_inputs():
    assert len(CASES) >= 40


def _store(root, n_points, value=0.5):
    path = demo_path("metaworld", "reach", 2, 64, 0, root)
    episodes = [
        {
            "point_cloud": np.full((5, n_points, 3), value, dtype=np.float32),
            "agent_pos": np.zeros((5, 9), dtype=np.float32),
            "action": np.zeros((5, 4), dtype=np.float32),
        }
        for _ in range(2)
    ]
    write_store(path, episodes, {"generator": "test"})
    return path


@pytest.mark.parametrize(
    ("points", "value", "message"),
    [(32, 0.5, "32 points per cloud, the run needs 64"), (64, np.nan, "NaN or infinite")],
)
def test_bad_store_refused_in_one_line(tmp_path, capsys, points, value, message):
    _store(tmp_path / "data", points, value)
    code = main([*TRAIN, "--results", str(tmp_path / "r"), "--data", str(tmp_path / "data")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_read_only_data_root_is_usable_for_reading(tmp_path, data_root, monkeypatch):
    """A complete store in a data root where no lock file can be made is read, not refused."""
    import mp1bench.data.demos as demos

    path = demos.generate_demos("reach", 2, 64, 0, data_root, progress=False)

    def no_lock(_path):
        raise PermissionError(13, "Permission denied", str(_path))

    monkeypatch.setattr(demos, "_exclusive", no_lock)
    assert demos.generate_demos("reach", 2, 64, 0, data_root, progress=False) == path


def test_a_corrupt_record_fails_its_own_run_only(tmp_path, capsys):
    jobs = [
        Job(resolve("mp1", task, 0, "smoke")[0], "main", "default") for task in ("reach", "push")
    ]
    bad = RunDir.of(jobs[0].spec.run_id, tmp_path)
    bad.path.mkdir(parents=True)
    bad.summary.write_text("{not json")
    good = RunDir.of(jobs[1].spec.run_id, tmp_path)
    good.path.mkdir(parents=True)
    good.evals.write_text(json.dumps({"success_rate": 1.0}) + "\n")  # no epoch
    states = [job_state(j, tmp_path) for j in jobs]
    assert states[0]["state"] == "failed" and "not valid JSON" in states[0]["error"]
    assert states[1]["state"] == "failed" and "not an evaluation record" in states[1]["error"]
    variant = Job(jobs[0].spec, "nfe", "nfe=2", ("nfe=2",))
    bad.variant_error("nfe=2").parent.mkdir(parents=True)
    bad.variant_error("nfe=2").write_text(json.dumps({"error": "UserError: unreadable weights"}))
    assert job_state(variant, tmp_path)["state"] == "failed"


def test_a_full_disk_at_a_checkpoint_is_one_line_and_keeps_the_old_one(
    tmp_path, data_root, capsys, monkeypatch
):
    import errno

    calls = []
    original = RunDir.save_checkpoint

    def fill_up(self, state):
        calls.append(state["epoch"])
        if len(calls) == 2:  # the disk is full at the second checkpoint
            raise OSError(errno.ENOSPC, "No space left on device", str(self.ckpt))
        original(self, state)

    monkeypatch.setattr(RunDir, "save_checkpoint", fill_up)
    args = ["train", "mp1", "button-press-topdown", "--profile", "smoke"]
    code = main([*args, "--results", str(tmp_path), "--data", str(data_root)])
    errors = [ln for ln in capsys.readouterr().err.splitlines() if "mp1bench:" in ln]
    assert code == 2 and len(errors) == 1, errors  # (progress bars aside) one line
    assert errors[0].startswith("mp1bench: error: No space left on device: ")
    spec, *_ = resolve("mp1", "button-press-topdown", 0, "smoke")
    ckpt = RunDir.of(spec.run_id, tmp_path).load_checkpoint()
    assert ckpt is not None and ckpt["epoch"] == 0  # the first checkpoint survived


def test_a_corrupt_summary_is_set_aside_and_the_run_trained_again(
    tmp_path, data_root, capsys, caplog
):
    """A summary.json that is not JSON (train) or not a summary (sweep) is renamed to
    summary.json.corrupt-<time> and the run trains again: exit 0, no traceback."""
    spec, *_ = resolve("mp1", "reach", 0, "smoke")
    run = RunDir.of(spec.run_id, tmp_path / "results")
    run.path.mkdir(parents=True)
    run.summary.write_text("{not json")
    roots = ["--results", str(tmp_path / "results"), "--data", str(data_root)]
    assert main([*TRAIN, *roots]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "set aside as summary.json.corrupt-" in caplog.text
    assert json.loads(run.summary.read_text())["run_id"] == spec.run_id
    run.summary.write_text("{}")
    experiment = tmp_path / "one.toml"
    experiment.write_text('profile = "smoke"\n' + GRID)
    assert main(["sweep", str(experiment), *roots]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "has no run_id" in caplog.text, err
    assert f"{spec.run_id} done" in out and "1 done" in out, out
    assert len(list(run.path.glob("summary.json.corrupt-*"))) == 2
    assert [
        e["epoch"] for e in [e.record() for e in RunRecords(run.path.name, run).evaluations()]
    ] == [0, 1, 2]
