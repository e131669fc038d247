"""The methods are the released code's: every form that once differed (issue: fidelity) is
checked against a reference computed from the formulas or from finite differences, and each
test fails when the old form is put back."""

import dataclasses
import math

import numpy as np
import pytest
import torch
from torch import nn

from baselines.flowpolicy import FlowPolicyConfig, FlowPolicyPolicy
from mp1bench.config import TRAIN_VERSION, TrainConfig
from mp1bench.data.sampler import WindowDataset, build_dataset, split_episodes
from mp1bench.data.store import EpisodeStore
from mp1bench.evaluate import rollout
from mp1bench.interface import Shapes
from mp1bench.nn.dispersive import dispersive_loss
from mp1bench.nn.ema import EMA, ema_decay
from mp1bench.nn.normalizer import MinMaxNormalizer
from mp1bench.nn.unet import SinusoidalEmbedding
from mp1bench.policies.mp1 import MeanFlow, MP1Config, MP1Policy, sample_times
from mp1bench.train import eval_epochs

SHAPES = Shapes(num_points=32, agent_pos_dim=9, action_dim=4)
TINY = {"down_dims": (16, 32), "time_embed_dim": 16, "point_dim": 16, "state_sizes": (16,)}


# --- row 1: the dispersive distances are divided by the batch maximum, with its gradient ---


def released_dispersive(z: torch.Tensor, tau: float = 1.0) -> torch.Tensor:
    """log mean exp(-D / max D / tau), D the squared cdist: the formula, written out."""
    d = torch.cdist(z, z) ** 2
    return torch.log(torch.exp(-d / d.max() / tau).mean())


def test_dispersive_gradient_matches_finite_differences_of_the_formula():
    z = torch.randn(6, 5, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    z.requires_grad_()
    assert torch.autograd.gradcheck(lambda x: dispersive_loss(x, 0.7, "batch_max"), (z,))
    torch.testing.assert_close(
        dispersive_loss(z, 0.7, "batch_max"), released_dispersive(z, 0.7), rtol=1e-10, atol=0
    )
    # the detached maximum gives the same value but not the gradient of that value
    assert not torch.autograd.gradcheck(
        lambda x: dispersive_loss(x, 0.7, "batch_max_detached"), (z,), raise_exception=False
    )


def test_dispersive_gradient_differs_from_the_detached_form_on_wide_features():
    g = torch.Generator().manual_seed(1)
    z = torch.randn(32, 2048, generator=g, dtype=torch.float64, requires_grad=True)
    (g_kept,) = torch.autograd.grad(dispersive_loss(z, scale="batch_max"), z)
    (g_ref,) = torch.autograd.grad(released_dispersive(z), z)
    (g_det,) = torch.autograd.grad(dispersive_loss(z, scale="batch_max_detached"), z)
    torch.testing.assert_close(g_kept, g_ref, rtol=1e-6, atol=1e-12)
    assert (g_kept - g_det).norm() > 0.5 * g_det.norm()


# --- rows 2, 3: MP1's U-Net sees raw t and r, each through its own encoder, summed ---


def test_mp1_time_path_is_raw_times_through_two_summed_encoders():
    torch.manual_seed(0)
    policy = MP1Policy(MP1Config(**TINY), SHAPES).double()
    unet = policy.unet
    seen = {}
    film = unet.down[0][0][0].film
    film.register_forward_pre_hook(lambda _m, args: seen.__setitem__("film", args[0]))
    b = 5
    t = torch.rand(b, dtype=torch.float64)
    r = t * torch.rand(b, dtype=torch.float64)
    z = torch.randn(b, SHAPES.horizon, SHAPES.action_dim, dtype=torch.float64)
    cond = torch.randn(b, policy.encoder.out_dim, dtype=torch.float64)
    policy.meanflow.u(z, r, t, cond)
    sin = SinusoidalEmbedding(16)
    mlp_t, mlp_r = unet.time_mlps
    assert mlp_t is not mlp_r and mlp_t[0].in_features == 16 and mlp_t[0].out_features == 64
    expected = mlp_t(sin(t)) + mlp_r(sin(r))  # raw times: no scale before the sinusoid
    torch.testing.assert_close(seen["film"][:, :16], expected, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(seen["film"][:, 16:], cond)


def test_mp1_one_step_sample_is_noise_minus_u_from_one_to_zero():
    torch.manual_seed(0)
    policy = MP1Policy(MP1Config(**TINY), SHAPES)
    noise = torch.randn(3, SHAPES.horizon, SHAPES.action_dim)
    cond = torch.randn(3, policy.encoder.out_dim)
    u = policy.unet(noise, torch.stack([torch.ones(3), torch.zeros(3)], -1), cond)
    torch.testing.assert_close(policy.sample(cond, noise), noise - u)


# --- MeanFlow.loss wired as the formulas say (injected e, t, r; a tiny asymmetric net) ---


class TinyNet(nn.Module):
    """u(z, (t, r), c) with features: asymmetric in t and r, smooth, float64."""

    def __init__(self) -> None:
        super().__init__()
        self.inp = nn.Linear(4 * 2 + 2 + 3, 16)
        self.out = nn.Linear(16, 4 * 2)

    def forward(self, sample, times, cond, return_features=False):
        h = torch.tanh(
            self.inp(
                torch.cat(
                    [sample.flatten(1), times * torch.tensor([1.0, -0.6], dtype=times.dtype), cond],
                    -1,
                )
            )
        )
        out = self.out(h).reshape(sample.shape)
        return (out, [h.reshape(-1, 4, 4), h[:, :8] * 2]) if return_features else out


def reference_meanflow_loss(net, x, cond, e, r, t, cfg: MP1Config):
    """The MP1 loss from its formulas: CFG-aware velocity as tangent, reference u(z, t, t | c)
    without gradient, d/dt u by central finite differences, adaptive weight, dispersive term."""
    tb = t[:, None, None]
    z = (1 - tb) * x + tb * e
    v = e - x
    with torch.no_grad():
        u_tt = net(z, torch.stack([t, t], -1), cond)
        v_tilde = cfg.cfg_scale * v + (1 - cfg.cfg_scale) * u_tt
        h = 1e-6
        up = net(z + h * v_tilde, torch.stack([t + h, r], -1), cond)
        um = net(z - h * v_tilde, torch.stack([t - h, r], -1), cond)
        target = v_tilde - (tb - r[:, None, None]) * (up - um) / (2 * h)
    u, features = net(z, torch.stack([t, r], -1), cond, return_features=True)
    d = ((u - target) ** 2).flatten(1).mean(1)
    mf = (d / (d.detach() + cfg.adaptive_eps) ** cfg.adaptive_power).mean()
    disp = sum(released_dispersive(f.flatten(1), cfg.dispersive_tau) for f in features)
    return mf + cfg.dispersive_weight * disp


def test_meanflow_loss_and_gradients_equal_the_formulas():
    torch.manual_seed(0)
    net = TinyNet().double()
    b = 8
    g = torch.Generator().manual_seed(3)
    x = torch.randn(b, 2, 4, generator=g, dtype=torch.float64)
    e = torch.randn(b, 2, 4, generator=g, dtype=torch.float64)
    cond = torch.randn(b, 3, generator=g, dtype=torch.float64)
    a, c = torch.rand(b, generator=g, dtype=torch.float64), torch.rand(b, generator=g).double()
    t, r = torch.maximum(a, c), torch.minimum(a, c)
    r[:3] = t[:3]
    cfg = MP1Config()
    loss, _ = MeanFlow(cfg, net, None).loss(x, cond, e=e, r=r, t=t)
    grads = torch.autograd.grad(loss, list(net.parameters()))
    ref = reference_meanflow_loss(net, x, cond, e, r, t, cfg)
    ref_grads = torch.autograd.grad(ref, list(net.parameters()))
    torch.testing.assert_close(loss, ref, rtol=1e-5, atol=0)
    for got, want in zip(grads, ref_grads):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-9)
    # the order of (t, r) matters: the swapped reference is another loss
    swapped = reference_meanflow_loss(net, x, cond, e, t, r, cfg)
    assert not torch.isclose(loss, swapped, rtol=1e-3)


# --- row 11: the share with r = t is floor(share * B) ---


@pytest.mark.parametrize(("b", "share", "count"), [(7, 0.5, 3), (5, 0.5, 2), (9, 0.25, 2)])
def test_share_r_equals_t_is_floored(b, share, count):
    cfg = MP1Config(share_r_equals_t=share)
    r, t = sample_times(b, cfg, torch.device("cpu"), torch.float32, torch.Generator())
    assert int((r == t).sum()) == count
    assert (r <= t).all()


# --- rows 4, 5: FlowPolicy's released loss and sampler ---


def reference_flowpolicy_loss(policy, x1, cond, x0, t, cfg: FlowPolicyConfig):
    """The released consistency-FM loss written from its formulas on the policy's U-Net."""
    r = torch.clamp(t + cfg.delta, max=1.0)
    edges = torch.linspace(0, 1, cfg.num_segments + 1, dtype=t.dtype)
    end = edges[torch.searchsorted(edges, t, side="left").clamp(min=1)]
    tb, rb, eb = (v[:, None, None] for v in (t, r, end))
    xt, xr, xe = (s * x1 + (1 - s) * x0 for s in (tb, rb, eb))
    vt = policy.unet(xt, 99 * t, cond)
    vr = policy.unet(xr, 99 * r, cond)
    ft = xt + (eb - tb) * vt
    fr = torch.where(rb < 1, xr + (eb - rb) * vr, xe)
    lf = ((ft - fr) ** 2).flatten(1).mean(1)
    keep = ((t < 1) & (end - t > 1.01 * cfg.delta))[:, None, None]
    lv = (keep * (vt - vr) ** 2).flatten(1).mean(1)
    return (lf + cfg.alpha * lv).mean()


def flowpolicy_case(alpha: float, **kw):
    torch.manual_seed(0)
    cfg = FlowPolicyConfig(**TINY, alpha=alpha, **kw)
    policy = FlowPolicyPolicy(cfg, SHAPES).double()
    g = torch.Generator().manual_seed(5)
    b = 8
    x1 = torch.randn(b, SHAPES.horizon, SHAPES.action_dim, generator=g, dtype=torch.float64)
    x0 = torch.randn(x1.shape, generator=g, dtype=torch.float64)
    cond = torch.randn(b, policy.encoder.out_dim, generator=g, dtype=torch.float64)
    # near a segment end (masked), exactly 1 (r = 1: f_r is the data), and ordinary times
    t = torch.tensor([0.3, 0.495, 0.5, 0.62, 0.995, 1.0, 0.01, 0.77], dtype=torch.float64)
    return cfg, policy, x1, cond, x0, t


@pytest.mark.parametrize("alpha", [1e-5, 1.0])
def test_flowpolicy_loss_and_gradients_equal_the_release(alpha):
    cfg, policy, x1, cond, x0, t = flowpolicy_case(alpha)
    params = list(policy.unet.parameters())
    loss, _ = policy.loss(x1, cond, x0=x0, t=t)
    grads = torch.autograd.grad(loss, params)
    ref = reference_flowpolicy_loss(policy, x1, cond, x0, t, cfg)
    ref_grads = torch.autograd.grad(ref, params)
    torch.testing.assert_close(loss, ref, rtol=1e-5, atol=0)
    for got, want in zip(grads, ref_grads):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-10)


def test_flowpolicy_gradient_includes_the_r_branch():
    cfg, policy, x1, cond, x0, t = flowpolicy_case(1e-5)
    params = list(policy.unet.parameters())
    full = torch.autograd.grad(policy.loss(x1, cond, x0=x0, t=t)[0], params)
    stopped_policy = FlowPolicyPolicy(dataclasses.replace(cfg, r_branch_grad=False), SHAPES)
    stopped_policy.load_state_dict(policy.state_dict())
    stopped_policy.double()
    stopped_params = list(stopped_policy.unet.parameters())
    stopped = torch.autograd.grad(stopped_policy.loss(x1, cond, x0=x0, t=t)[0], stopped_params)
    diff = sum((a - b).norm() ** 2 for a, b in zip(full, stopped)) ** 0.5
    assert diff > 0.1 * sum(a.norm() ** 2 for a in full) ** 0.5


def test_flowpolicy_velocity_term_is_masked():
    cfg, policy, x1, cond, x0, t = flowpolicy_case(1.0)
    loss, _ = policy.loss(x1, cond, x0=x0, t=t)
    with torch.no_grad():  # the unmasked velocity term gives another loss
        r = torch.clamp(t + cfg.delta, max=1.0)
        vt = policy.unet(t[:, None, None] * x1 + (1 - t[:, None, None]) * x0, 99 * t, cond)
        vr = policy.unet(r[:, None, None] * x1 + (1 - r[:, None, None]) * x0, 99 * r, cond)
        unmasked_extra = ((vt - vr) ** 2).flatten(1).mean(1)[[1, 4, 5]].sum() / len(t)
    assert unmasked_extra > 1e-6
    ref = reference_flowpolicy_loss(policy, x1, cond, x0, t, cfg)
    torch.testing.assert_close(loss, ref, rtol=1e-6, atol=0)


@pytest.mark.parametrize("nfe", [1, 3])
def test_flowpolicy_sampler_takes_euler_steps_from_eps(nfe):
    cfg, policy, _x1, cond, _x0, _t = flowpolicy_case(1e-5, nfe=nfe)
    noise = torch.randn(8, SHAPES.horizon, SHAPES.action_dim, dtype=torch.float64)
    x = noise
    with torch.no_grad():
        for i in range(nfe):
            time = torch.full((8,), i / nfe * (1 - cfg.eps) + cfg.eps, dtype=torch.float64)
            x = x + policy.unet(x, 99 * time, cond) / nfe
        torch.testing.assert_close(policy.sample(cond, noise), x)


# --- row 6: the EMA warm-up of MP1's (and DP3's) EMAModel ---


def test_ema_decay_is_zero_for_two_updates_then_one_minus_k_power():
    want = [0.0, 0.0] + [min(0.9999, 1 - k**-0.75) for k in range(2, 50)]
    assert [ema_decay(k) for k in range(50)] == pytest.approx(want, abs=0, rel=1e-15)
    assert ema_decay(10**9) == 0.9999
    model = nn.Linear(1, 1, bias=False)
    ema = EMA(model)
    values, average = [3.0, 5.0, 7.0, 11.0], None
    for k, value in enumerate(values):
        with torch.no_grad():
            model.weight.fill_(value)
        ema.update(model)
        d = want[k]
        average = value if average is None else d * average + (1 - d) * value
    assert ema.model.weight.item() == pytest.approx(average, rel=1e-6)
    assert average == pytest.approx(
        want[3] * (want[2] * 5.0 + (1 - want[2]) * 7.0) + (1 - want[3]) * 11.0
    )


# --- row 12: a near-constant dimension is shifted by its minimum ---


def test_normalizer_shifts_near_constant_dimensions_by_their_minimum():
    x = np.array([[2.0, 0.0, 1.0], [2.0, 1.0, 1.00005], [2.0, 4.0, 1.00002]])
    norm = MinMaxNormalizer.fit({"a": x})
    y = norm.normalize("a", torch.as_tensor(x)).numpy()
    np.testing.assert_allclose(y[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(y[:, 2], x[:, 2] - 1.0, atol=1e-12)  # centring gives -2.5e-5
    np.testing.assert_allclose(y[:, 1], [-1.0, -0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(norm.unnormalize("a", torch.as_tensor(y)).numpy(), x, atol=1e-12)


# --- row 8 and the released profile's data: pad_after, 19 of 20 trained, normaliser on 20 ---


def tiny_store(n: int, length: int = 6, extreme: int | None = None) -> EpisodeStore:
    rng = np.random.default_rng(0)
    t = n * length
    arrays = {
        "point_cloud": rng.normal(size=(t, 8, 3)).astype(np.float32),
        "agent_pos": rng.normal(size=(t, 9)).astype(np.float32),
        "action": rng.uniform(-1, 1, size=(t, 4)).astype(np.float32),
    }
    if extreme is not None:
        arrays["action"][extreme * length] = 50.0
    ends = np.arange(1, n + 1) * length
    return EpisodeStore(path=None, arrays=arrays, episode_ends=ends)  # type: ignore[arg-type]


def test_pad_after_three_gives_one_more_window_per_episode():
    store = tiny_store(3)
    dp3 = WindowDataset(store, 4, 2, 3)
    released = WindowDataset(store, 4, 2, 3, pad_after=3)
    assert len(released) == len(dp3) + 3


def test_released_split_trains_19_of_20_and_fits_the_normaliser_on_20():
    train, val = split_episodes(20, 0.02)
    assert len(train) == 19 and len(val) == 1
    store = tiny_store(20, extreme=val[0])
    cfg = TrainConfig(n_demos=20, val_ratio=0.02, pad_after=3)
    dataset, norm = build_dataset(store, cfg)
    start, end = store.episode_bounds(val[0])
    assert not np.isin(dataset.indices, np.arange(start, end)).any()
    assert len(dataset) == 19 * (6 - 4 + 1 + 1 + 3)
    assert norm.unnormalize("action", torch.ones(4)).max().item() == pytest.approx(50.0)


def test_eval_epochs_of_the_released_loop():
    assert eval_epochs(TrainConfig(epochs=1004, eval_every=200, eval_last=False)) == [
        0,
        200,
        400,
        600,
        800,
        1000,
    ]
    assert eval_epochs(TrainConfig(epochs=1004, eval_every=200))[-1] == 1004


# --- row 10: the released runners only look at the last 2 steps of each chunk ---


class ScriptedEnv:
    """An env whose info["success"] follows a fixed per-step pattern."""

    def __init__(self, pattern: list[bool]) -> None:
        self.pattern = pattern
        self.episode_length = len(pattern)

    def reset(self, seed=None):
        self.steps = 0
        return {"x": np.zeros(1, np.float32)}, {}

    def step(self, action):
        self.steps += 1
        done = self.steps >= self.episode_length
        return (
            {"x": np.zeros(1, np.float32)},
            0.0,
            False,
            done,
            {"success": self.pattern[self.steps - 1]},
        )


def act3(_obs, _gen):
    return torch.zeros(1, 3, 1)


def test_released_success_ignores_a_chunks_first_step():
    pattern = [False] * 9
    pattern[3] = True  # the first step of the second chunk only
    assert rollout(ScriptedEnv(pattern), act3, [0], 2, "any").success == [True]
    assert rollout(ScriptedEnv(pattern), act3, [0], 2, "any", tail=2).success == [False]
    pattern[4] = True
    assert rollout(ScriptedEnv(pattern), act3, [0], 2, "any", tail=2).success == [True]


def test_released_final_success_is_the_mean_of_the_last_two_steps():
    pattern = [False] * 8 + [True]
    assert rollout(ScriptedEnv(pattern), act3, [0], 2, "final").success == [True]
    assert rollout(ScriptedEnv(pattern), act3, [0], 2, "final", tail=2).success == [0.5]
    assert math.isclose(
        rollout(ScriptedEnv(pattern), act3, [0, 1], 2, "final", tail=2).success_rate, 0.5
    )


# --- resolved settings: method train defaults, the released profile, versioned run ids ---


def test_released_methods_pad_three_after_and_dp3_keeps_its_own():
    from mp1bench.profiles import resolve

    for method, pad in [("mp1", 3), ("flowpolicy", 3), ("dp3", 2), ("simple_dp3", 2)]:
        _spec, _p, train, _prof = resolve(method, "door-open", 0, "smoke")
        assert train.pad_after_steps == pad and train.n_action_steps == 3


def test_released_profile_is_the_release_recipe_and_paper_the_text():
    from mp1bench.profiles import resolve

    _s, _p, rel, prof = resolve("mp1", "door-open", 0, "released")
    assert (rel.n_demos, rel.val_ratio, rel.epochs, rel.schedule_epochs) == (20, 0.02, 1004, 3000)
    assert (rel.eval_last, rel.success_rule, rel.episode_length) == (False, "released", 0)
    assert not prof.reduced and prof.deviations
    _s, _p, rel_adroit, _ = resolve("mp1", "adroit-door", 0, "released")
    assert rel_adroit.episode_length == 300 and rel_adroit.epochs == 1004
    _s, _p, paper, prof = resolve("mp1", "door-open", 0, "paper")
    assert (paper.n_demos, paper.val_ratio, paper.epochs, paper.eval_last) == (10, 0.0, 1000, True)
    assert paper.success_rule == "task" and prof.is_paper and not prof.reduced


def test_run_id_changes_with_the_camera_and_the_method_version(monkeypatch):
    from mp1bench import registry
    from mp1bench.profiles import resolve

    base = resolve("mp1", "door-open", 0, "smoke")[0]
    assert base.versions == {"method": MP1Policy.version, "suite": 2, "train": TRAIN_VERSION}
    assert base.task_settings["camera"] == "corner2"
    find = registry.find_task

    def other_camera(task):
        suite, info = find(task)
        return suite, dataclasses.replace(info, camera="corner3")

    monkeypatch.setattr(registry, "find_task", other_camera)
    assert resolve("mp1", "door-open", 0, "smoke")[0].run_id != base.run_id
    monkeypatch.setattr(registry, "find_task", find)
    monkeypatch.setattr(MP1Policy, "version", MP1Policy.version + 1)
    assert resolve("mp1", "door-open", 0, "smoke")[0].run_id != base.run_id
