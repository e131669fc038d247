"""The commands that look without training: `list` policies and tasks, `config` as JSON and as
TOML-like lines, `show` without a task."""

import json

from mp1bench.cli import main
from mp1bench.profiles import resolve


def test_list_policies(capsys):
    assert main(["list", "policies"]) == 0
    assert "mp1" in capsys.readouterr().out


def listed(out):
    """Return {suite: (count in its heading, names listed under it)} of `list tasks`."""
    suites = {}
    for line in out.splitlines():
        if not line.startswith(" "):  # "metaworld (34 tasks)", then "  easy (21): a, b, ..."
            suite, count = line.split(" (")
            suites[suite] = (int(count.split()[0]), [])
        else:
            suites[suite][1].extend(line.split(": ")[1].split(", "))
    return suites


def test_list_tasks_counts_what_it_lists_and_table1_lists_fewer(capsys):
    assert main(["list", "tasks"]) == 0
    every = listed(capsys.readouterr().out)
    assert main(["list", "tasks", "--table1"]) == 0
    table1 = listed(capsys.readouterr().out)
    for suites in (every, table1):
        assert all(count == len(names) for count, names in suites.values()), suites
    assert set(table1["metaworld"][1]) < set(every["metaworld"][1])


def test_config_json_is_the_resolved_run(capsys):
    assert main(["config", "mp1", "nfe=2", "--task", "door-open", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    spec, pcfg, tcfg, _ = resolve("mp1", "door-open", 0, "cpu", ["nfe=2"])
    assert set(out) == {
        "profile",
        "task",
        "run_id_seed0",
        "versions",
        "train",
        "policy",
        "task_settings",
    }
    assert out["profile"] == "cpu" and out["task"] == "door-open"
    assert out["run_id_seed0"] == spec.run_id and out["policy"]["nfe"] == 2
    assert out["train"]["epochs"] == tcfg.epochs


def test_config_without_a_task_says_which_it_took(capsys):
    assert main(["config", "dp3", "--profile", "smoke"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# dp3 on ") and "(no --task: the first task of the" in out
    assert "# run id at seed 0: " in out
    for section in ("[versions]", "[train]", "[policy]", "[task_settings]"):
        assert f"\n{section}\n" in out
    assert "\nepochs = 2\n" in out  # the smoke profile's


def test_show_needs_a_task_or_table1(capsys, tmp_path):
    assert main(["show", "--results", str(tmp_path)]) == 2
    assert "name a TASK, or give --table1" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
