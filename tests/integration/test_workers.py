"""Evaluation envs stepped in worker processes (`eval_workers`) give the in-process evaluation's
per-episode results on a real Meta-World task: the same seeds, steps, rewards and successes."""

import pytest
import torch

from mp1bench import registry
from mp1bench.evaluate.evaluator import RunEvaluator
from mp1bench.interface import Shapes
from mp1bench.latency import build_policy
from mp1bench.profiles import configs_of, resolve

pytestmark = pytest.mark.slow
TASK = "door-open"
SETTINGS = ["episode_length=45", "eval_episodes=3", "eval_batch=3"]
PER_EPISODE = ("success", "success_rate", "seeds", "success_step", "steps", "mean_reward")


def test_worker_processes_give_the_in_process_episodes(tmp_path):
    spec = resolve("dp3", TASK, 0, "smoke", SETTINGS)[0]
    _, info = registry.find_task(TASK)
    pcfg, cfg = configs_of(spec)
    shapes = Shapes(
        num_points=cfg.num_points,
        agent_pos_dim=info.agent_pos_dim,
        action_dim=info.action_dim,
        horizon=cfg.horizon,
        n_obs_steps=cfg.n_obs_steps,
        n_action_steps=cfg.n_action_steps,
    )
    policy = build_policy("dp3", shapes, "smoke", "cpu", {"dp3": {"ddim_steps": 2}})
    records = {}
    for workers in (1, 2):
        _, cfg = configs_of(spec, [f"eval_workers={workers}"])
        evaluator = RunEvaluator(spec, cfg, torch.device("cpu"), tmp_path, progress=False)
        envs = evaluator.make_envs()
        assert len(envs) == 3 and (workers == 1) != hasattr(envs[0], "submit_chunk")
        try:
            records[workers] = evaluator.evaluate(policy, envs)
        finally:
            for env in envs:
                env.close()
    assert records[1]["steps"] == [45, 45, 45]  # the episode length reached every worker
    assert {k: records[2][k] for k in PER_EPISODE} == {k: records[1][k] for k in PER_EPISODE}
