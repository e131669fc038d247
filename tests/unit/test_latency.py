"""The latency benchmark's columns, the NFE each method claims, and the fast inference path."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from mp1bench.interface import Shapes
from mp1bench.latency import (
    COLUMNS,
    build_policy,
    count_net_calls,
    measure_latency,
    random_batch,
)
from mp1bench.report.tables import latency_markdown
from mp1bench.runner.cost import estimate_sweep_cost, format_sweep_cost

TINY = {"all": {"down_dims": [16, 32], "time_embed_dim": 16}}
SHAPES = Shapes(num_points=32, agent_pos_dim=9, action_dim=4)
METHODS = ["mp1", "dp3", "flowpolicy", "simple_dp3"]


@pytest.fixture(autouse=True)
def one_thread():
    """Time tiny nets on one thread: more only thrash a shared machine's cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def tiny(method: str, **extra) -> torch.nn.Module:
    overrides = {**TINY, method: extra} if extra else TINY
    return build_policy(method, SHAPES, size="smoke", overrides=overrides)


def test_measure_latency_columns():
    rows = measure_latency(
        METHODS,
        size="smoke",
        warmup=1,
        reps=3,
        train=True,
        train_reps=1,
        num_points=32,
        policy_overrides=TINY,
    )
    assert [r["method"] for r in rows] == METHODS
    for r in rows:
        assert tuple(r) == COLUMNS
        assert r["median_ms"] > 0 and r["iqr_ms"] >= 0 and r["unet_ms"] > 0
        assert r["train_step_ms"] > 0 and r["train_batch"] == 32
        assert 0 < r["unet_params_m"] <= r["params_m"]
        assert r["reps"] == 3 and r["device"] == "cpu" and r["device_name"]
    assert "x mp1" in latency_markdown(rows)


def test_measure_latency_fast_path_and_no_train():
    rows = measure_latency(
        ["mp1"], size="smoke", warmup=1, reps=2, fast=True, num_points=32, policy_overrides=TINY
    )
    assert rows[0]["fast"] and rows[0]["train_step_ms"] is None


@pytest.mark.parametrize(
    "method, extra, expected",
    [
        ("mp1", {}, 1),
        ("flowpolicy", {}, 1),
        ("dp3", {}, 10),
        ("simple_dp3", {}, 10),
        ("mp1", {"nfe": 2}, 2),
        ("flowpolicy", {"nfe": 2}, 2),
        ("dp3", {"ddim_steps": 5}, 5),
    ],
)
def test_nfe_is_the_number_of_unet_calls(method, extra, expected):
    policy = tiny(method, **extra)
    obs = random_batch(SHAPES, 2, "cpu")
    assert policy.nfe == expected
    assert count_net_calls(policy, obs) == expected


@pytest.mark.parametrize("method", METHODS)
def test_fast_path_equals_plain_path(method):
    policy = tiny(method)
    obs = random_batch(SHAPES, 3, "cpu", seed=1)
    plain = policy.predict_action(obs, generator=torch.Generator().manual_seed(5))
    policy.enable_fast_inference(batch=3, device="cpu")
    assert policy.fast_inference
    fast = policy.predict_action(obs, generator=torch.Generator().manual_seed(5))
    torch.testing.assert_close(fast, plain)
    again = policy.predict_action(obs, generator=torch.Generator().manual_seed(5))
    torch.testing.assert_close(again, plain)  # the buffer is refilled, not reused stale
    noise = torch.randn(3, SHAPES.horizon, SHAPES.action_dim)
    torch.testing.assert_close(policy.predict_action(obs, noise=noise), _plain(policy, obs, noise))
    other = random_batch(SHAPES, 2, "cpu")  # another batch size: the plain path
    assert policy.predict_action(other).shape == (2, SHAPES.n_action_steps, SHAPES.action_dim)
    policy.disable_fast_inference()
    assert not policy.fast_inference


def _plain(policy, obs, noise):
    fast, policy._fast = policy._fast, None
    try:
        return policy.predict_action(obs, noise=noise)
    finally:
        policy._fast = fast


def test_default_predict_action_unchanged_and_seeded():
    policy = tiny("mp1")
    obs = random_batch(SHAPES, 2, "cpu")
    torch.manual_seed(3)
    a = policy.predict_action(obs)
    torch.manual_seed(3)
    noise = torch.randn(2, SHAPES.horizon, SHAPES.action_dim)
    torch.testing.assert_close(a, policy.predict_action(obs, noise=noise))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_generator_on_another_device():
    policy = tiny("mp1").cuda()
    obs = random_batch(SHAPES, 2, "cuda")
    out = policy.predict_action(obs, generator=torch.Generator().manual_seed(0))
    ref = policy.predict_action(
        obs,
        noise=torch.randn(
            2, SHAPES.horizon, SHAPES.action_dim, generator=torch.Generator().manual_seed(0)
        ).cuda(),
    )
    torch.testing.assert_close(out, ref)
    gpu = torch.Generator(device="cuda").manual_seed(0)
    policy.cpu()
    cpu_obs = {k: v.cpu() for k, v in obs.items()}
    assert policy.predict_action(cpu_obs, generator=gpu).device.type == "cpu"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("method", METHODS)
def test_cuda_graph_equals_plain_path(method):
    policy = tiny(method).cuda()
    obs = random_batch(SHAPES, 1, "cuda", seed=2)
    plain = policy.predict_action(obs, generator=torch.Generator("cuda").manual_seed(1))
    policy.enable_fast_inference(1, "cuda", cuda_graph=True, obs_example=obs)
    fast = policy.predict_action(obs, generator=torch.Generator("cuda").manual_seed(1))
    torch.testing.assert_close(fast, plain, rtol=1e-4, atol=1e-5)


def test_estimate_sweep_cost():
    def job(method, epochs=16, every=4, episodes=10):
        train = {
            "epochs": epochs,
            "eval_every": every,
            "eval_episodes": episodes,
            "n_demos": 10,
            "batch_size": 32,
        }
        return SimpleNamespace(spec=SimpleNamespace(method=method, train=train))

    jobs = [job("mp1"), job("mp1"), job("dp3"), job("other")]
    cost = estimate_sweep_cost(
        jobs,
        {"mp1": 100.0, "dp3": 60.0},
        {"mp1": 36.0, "dp3": 360.0},
        steps_per_epoch=60,
        device="test cpu",
    )
    mp1 = cost["per_method"]["mp1"]
    assert mp1["runs"] == 2 and mp1["train_steps"] == 2 * 17 * 60  # epochs 0 .. 16
    assert mp1["train_h"] == pytest.approx(2 * 17 * 60 * 0.1 / 3600)
    assert mp1["eval_episodes"] == 2 * 5 * 10  # epochs 0, 4, 8, 12, 16
    assert mp1["eval_h"] == pytest.approx(100 * 36 / 3600)
    assert cost["per_method"]["dp3"]["eval_h"] == pytest.approx(50 * 360 / 3600)
    assert cost["total"]["runs"] == 3 and cost["runs"] == 4
    assert cost["unmeasured"] == ["other"]
    assert cost["total"]["total_h"] == pytest.approx(
        sum(r["total_h"] for r in cost["per_method"].values())
    )
    text = format_sweep_cost(cost)
    assert "test cpu" in text and "other" in text


def test_cuda_without_cuda_is_one_line(monkeypatch, tmp_path, capsys):
    from mp1bench.cli import main
    from mp1bench.errors import UserError

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(UserError, match="device cuda asked for, but torch sees no CUDA device"):
        measure_latency(["mp1"], size="smoke", device="cuda")
    assert (
        main(["latency", "--methods", "mp1", "--device", "cuda", "--results", str(tmp_path)]) == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mp1bench: error: device cuda"), err
    assert not (tmp_path / "latency").exists()
