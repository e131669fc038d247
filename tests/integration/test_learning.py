"""MP1 learns for real: trained on door-open demos at a test-sized configuration, its one-step
policy opens the door in at least half of 10 evaluation episodes, which a policy that outputs
constant actions does not."""

import json

import numpy as np
import pytest
import torch

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.data.demos import eval_seed
from mp1bench.evaluate import rollout
from mp1bench.profiles import resolve
from mp1bench.records.layout import RunDir

pytestmark = pytest.mark.slow
# 441 steps (7 epochs of 63 batches), evaluated once, at the end: the committed cpu-profile run
# (4e21296a5cc3, 15 epochs) was at 90% at its epoch 6 and 70-80% after it
OVERRIDES = ["epochs=6", "eval_epochs=[6]"]


def test_mp1_opens_the_door(tmp_path, data_root):
    args = [
        "train",
        "mp1",
        "door-open",
        "--profile",
        "cpu",
        "--results",
        str(tmp_path),
        "--data",
        str(data_root),
        *OVERRIDES,
    ]
    assert main(args) == 0
    spec, *_ = resolve("mp1", "door-open", 0, "cpu", OVERRIDES)
    summary = json.loads(RunDir.of(spec.run_id, tmp_path).summary.read_text())
    assert summary["eval_epochs"] == [6]
    assert summary["final"] >= 0.5, summary["success_rates"]


def test_constant_actions_fail_the_same_bar():
    suite, info = registry.find_task("door-open")
    env = suite.make_env("door-open", 1, 128)
    seeds = [eval_seed(0, e) for e in range(10)]
    try:
        for const in (np.zeros(4), np.array([0.0, 1.0, 0.0, 0.0])):
            act = torch.as_tensor(const, dtype=torch.float32).view(1, 1, 4)
            res = rollout(env, lambda _obs, _gen, a=act: a, seeds, 2, info.success_rule)
            assert sum(res.success) < 5, (const, res.success)
    finally:
        env.close()
