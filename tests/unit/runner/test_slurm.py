"""Slurm requests are checked against the partitions sinfo reports before anything is
submitted (the cluster itself: tests/integration/test_slurm.py)."""

import re

import pytest

from mp1bench.errors import UserError
from mp1bench.runner.slurm import SlurmOptions, check_request, parse_sinfo


def test_slurm_request_checked_against_the_partition():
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
