"""Experiment files expand to the right specs (Table 1's 444 runs, ablations that reuse or
add runs, every built-in experiment) and are checked before anything runs: names that would
leave the results root, two variants named alike, an entry listed twice, a file that is no
regular file; and the CLI refuses counts and seeds out of range in one line."""

from __future__ import annotations

import os

import pytest

from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.grid import expand, experiment_names

GRID = """
[[grid]]
name = "{grid}"
methods = {methods}
tasks = ["reach"]
seeds = [0]
variants = {variants}
"""


def _exp(tmp_path, name=None, grid="main", methods='["mp1"]', variants='[{name = "a"}]'):
    path = tmp_path / "e.toml"
    head = f'name = "{name}"\n' if name is not None else ""
    path.write_text(head + GRID.format(grid=grid, methods=methods, variants=variants))
    return str(path)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "../../../escaped"}, "experiment name '../../../escaped'"),
        ({"name": "/abs/escaped"}, "experiment name '/abs/escaped'"),
        ({"grid": "../up"}, "grid name"),
        ({"variants": '[{name = "x/../../y"}]'}, "variant of"),
        ({"variants": '[{name = ""}]'}, "name '' must be"),
        ({"variants": '[{name = "a"}, {name = "a", overrides = {lr = 1e-3}}]'}, "named alike"),
        ({"methods": '["mp1", "mp1"]'}, "an entry twice"),
    ],
)
def test_a_bad_experiment_is_refused_before_anything_runs(tmp_path, kwargs, match):
    with pytest.raises(UserError, match=match):
        expand(_exp(tmp_path, **kwargs))


def test_an_experiment_that_is_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(UserError, match="not a regular file"):
        expand(str(fifo))


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "mini", "--jobs", "0", "--dry-run"],
        ["sweep", "mini", "--jobs", "-1", "--dry-run"],
        ["train", "mp1", "reach", "--seed", "4294967296"],
        ["train", "mp1", "reach", "lr=inf"],
        ["train", "mp1", "reach", "cfg_scale=nan"],
    ],
)
def test_out_of_range_arguments_are_one_line_errors(argv, capsys, tmp_path):
    assert main([*argv, "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert not (tmp_path / "records").exists()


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


def test_a_group_filter_keeps_only_its_groups_and_names_the_closest_of_an_unknown_one(capsys):
    jobs = expand("ablations", seeds=[0], profile="cpu", groups=["dispersive", "cfg_form"]).jobs
    assert {j.group for j in jobs} == {"dispersive", "cfg_form"} and len(jobs) == 40
    with pytest.raises(UserError, match="Did you mean 'flow_ratio'"):
        expand("ablations", groups=["flow_ratios"])
    assert main(["status", "ablations", "--profile", "cpu", "--seeds", "0", "--groups",
                 "dispersive"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "dispersive" in out and "flow_ratio" not in out
