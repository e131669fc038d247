"""Experiment files are checked before anything runs: names that would leave the results
root, two variants named alike, an entry listed twice, a file that is no regular file; and
the CLI refuses counts and seeds out of range in one line."""

from __future__ import annotations

import os

import pytest

from mp1bench.cli import main
from mp1bench.errors import UserError
from mp1bench.grid import expand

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
