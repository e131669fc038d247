"""The plugin contract, held by every registered policy and task suite: the built-ins, the two
worked examples (examples/plugin_policy, examples/plugin_suite) and the test fixture plugin
(tests/fixtures/fakeplugin), installed here as a user installs them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mp1bench import registry
from mp1bench.cli import main
from mp1bench.data.demos import demo_seed, record_episode
from mp1bench.interface import Shapes
from mp1bench.nn.normalizer import MinMaxNormalizer
from mp1bench.profiles import resolve

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
PLUGINS = {
    "mp1bench-example-policy": ROOT / "examples" / "plugin_policy",
    "mp1bench-example-suite": ROOT / "examples" / "plugin_suite",
    "mp1bench-fake": ROOT / "tests" / "fixtures" / "fakeplugin",
}
BUILTIN_POLICIES = registry.POLICIES.names()
BUILTIN_SUITES = registry.TASK_SUITES.names()
POLICIES = [*BUILTIN_POLICIES, "example_bc", "fake_mlp", "hand_mlp"]  # hand_mlp: no Policy base
SUITES = [*BUILTIN_SUITES, "mw_topview", "fake"]
TASK = "button-press-topdown"  # outside Table 1: no inference-only variants, a short run


@pytest.fixture(scope="module", autouse=True)
def plugins(plugins_on_path):
    plugins_on_path("example_policy", "example_suite", "fake")


def test_every_registered_plugin_is_under_contract():
    assert set(registry.POLICIES.names()) == set(POLICIES)
    assert set(registry.TASK_SUITES.names()) == set(SUITES)


def _batch(shapes: Shapes, b: int = 4) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    to, h = shapes.n_obs_steps, shapes.horizon
    return {
        "point_cloud": torch.randn(b, to, shapes.num_points, 3, generator=g),
        "agent_pos": torch.randn(b, to, shapes.agent_pos_dim, generator=g),
        "action": 100 + 10 * torch.rand(b, h, shapes.action_dim, generator=g),  # env units
    }


@pytest.mark.parametrize("method", POLICIES)
def test_policy_contract(method):
    """Builds at smoke size; finite loss whose backward reaches every trainable parameter;
    predict_action gives (B, n_action_steps, Da) in env units; nfe counts the net's calls."""
    _, pcfg, cfg, _ = resolve(method, TASK, 0, "smoke")
    shapes = Shapes(cfg.num_points, 9, 4, cfg.horizon, cfg.n_obs_steps, cfg.n_action_steps)
    torch.manual_seed(0)
    policy = registry.get_policy_class(method)(pcfg, shapes)
    batch = _batch(shapes)
    policy.set_normalizer(MinMaxNormalizer.fit({k: v for k, v in batch.items()}))
    policy.train()
    loss, logs = policy.compute_loss(batch)
    assert loss.ndim == 0 and torch.isfinite(loss), loss
    loss.backward()
    missed = [n for n, p in policy.named_parameters() if p.requires_grad and p.grad is None]
    assert not missed, f"{method}: no gradient reaches {missed[:5]}"
    calls = []
    hook = policy.network.register_forward_hook(lambda *_: calls.append(1))
    policy.eval()
    obs = {k: batch[k] for k in ("point_cloud", "agent_pos")}
    action = policy.predict_action(obs)
    hook.remove()
    assert action.shape == (4, shapes.n_action_steps, 4)
    assert len(calls) == policy.nfe, (method, len(calls), policy.nfe)
    assert 50 < float(action.mean()) < 160  # unnormalised: the data are 100-110, not [-1, 1]


@pytest.mark.parametrize("method", POLICIES)
def test_policy_trains_through_the_cli(method, tmp_path, data_root, capsys):
    task = "fake-reach" if method == "fake_mlp" else TASK
    args = ["train", method, task, "--profile", "smoke"]
    assert main([*args, "--results", str(tmp_path), "--data", str(data_root)]) == 0
    assert "top-5 success" in capsys.readouterr().out
    spec, _, cfg, _ = resolve(method, task, 0, "smoke")
    evals = (tmp_path / "records" / spec.run_id / "evals.jsonl").read_text().splitlines()
    assert len(evals) == cfg.epochs + 1  # every epoch of the smoke profile is evaluated


@pytest.mark.parametrize("suite_name", SUITES)
def test_suite_contract(suite_name):
    """Reset / step / point-cloud shapes, agent_pos dims, success flags, and the expert
    succeeding on two episodes (Adroit's planner, a minute an episode: five steps only)."""
    suite = registry.all_suites()[suite_name]
    task = suite.task_names()[0]
    info = suite.task_info(task)
    assert info.name == task and info.suite == suite_name
    env = suite.make_env(task, 1, 32)
    try:
        obs, start = env.reset(seed=1)
        assert obs["point_cloud"].shape == (32, 3) and obs["point_cloud"].dtype == np.float32
        assert obs["agent_pos"].shape == (info.agent_pos_dim,)
        assert np.isfinite(obs["point_cloud"]).all() and start["success"] is False
        obs, reward, terminated, truncated, step_info = env.step(np.zeros(info.action_dim))
        assert obs["point_cloud"].shape == (32, 3) and isinstance(reward, float)
        assert isinstance(step_info["success"], bool)
        expert = suite.expert(task)
        length = 5 if suite_name == "adroit" else info.episode_length
        for episode in range(1 if suite_name == "adroit" else 2):
            arrays, successes, last = record_episode(env, expert, demo_seed(0, episode), length)
            assert arrays["action"].shape == (len(arrays["action"]), info.action_dim)
            if suite_name != "adroit":
                ok = last if info.success_rule == "final" else successes > 0
                assert ok, f"{suite_name} {task}: the expert failed episode {episode}"
    finally:
        env.close()
