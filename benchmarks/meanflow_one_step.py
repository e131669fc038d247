"""Why MP1's one-step error falls less than DP3's in the overfit test: a diagnosis.

Trains the tiny MP1 policy of `tests/unit/test_baselines.py` (same sizes, data, optimiser and
steps) and measures, on its own training conditions:
- the one-step error drop (the overfit test's number) and that of 2- and 4-step samples;
- on the overfit data every condition has one action sequence x_c, so the exact average
  velocity is u(z, 0, 1 | c) = z - x_c: its z-Jacobian is the identity. The script reports
  how far the learnt Jacobian is from it, and how much of the error is the output varying with
  the noise (std over z of z - u) rather than a bias;
- a Gaussian problem with a closed form (actions ~ N(mu, diag(s^2)) under one condition:
  u(z, 0, 1) = z - mu - s * z): the relative error of the learnt u(z, 0, 1) and of the
  one-step samples' mean and std.

    python benchmarks/meanflow_one_step.py [--steps 400] [--seeds 0 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit"))
from test_baselines import SHAPES, action_error, make_policy  # noqa: E402


def train(policy, batch_fn, steps: int, lr: float = 1e-3) -> None:
    opt = torch.optim.AdamW(policy.parameters(), lr=lr)
    for i in range(steps):
        loss, _ = policy.compute_loss(batch_fn(i))
        opt.zero_grad()
        loss.backward()
        opt.step()


def u_one_step(policy, cond, z):
    """u(z, r=0, t=1 | cond) in normalised units."""
    b = z.shape[0]
    times = torch.stack([torch.ones(b), torch.zeros(b)], -1)
    return policy.unet(z, times * policy.config.time_scale, cond)


def overfit_case(seed: int, steps: int) -> dict[str, float]:
    torch.manual_seed(seed)
    policy, data = make_policy("mp1")
    before, _ = action_error(policy, data)
    batch = {k: v.repeat(4, *([1] * (v.dim() - 1))) for k, v in data.items()}
    train(policy, lambda _i: batch, steps)
    after, _ = action_error(policy, data)
    policy.eval()
    out = {"drop_1": before / after}
    for nfe in (2, 4):
        policy.config = dataclasses.replace(policy.config, nfe=nfe)
        out[f"drop_{nfe}"] = before / action_error(policy, data)[0]
    with torch.no_grad():
        cond = policy.encode(data)[:1].repeat(256, 1)
        z = torch.randn(256, SHAPES.horizon, SHAPES.action_dim, generator=torch.Generator())
        resid = z - u_one_step(policy, cond, z)  # should be the constant x_c
        x_c = policy.normalizer.normalize("action", data["action"][:1])
        out["resid_std_over_z"] = resid.std(0).mean().item()
        out["resid_bias"] = (resid.mean(0) - x_c[0]).abs().mean().item()
    z0 = torch.randn(1, SHAPES.horizon, SHAPES.action_dim)
    jac = torch.autograd.functional.jacobian(lambda q: u_one_step(policy, cond[:1], q), z0)
    jac = jac.reshape(z0.numel(), z0.numel())
    out["jacobian_rel_dev"] = ((jac - torch.eye(z0.numel())).norm() / z0.numel() ** 0.5).item()
    return out


def gaussian_case(seed: int, steps: int) -> dict[str, float]:
    torch.manual_seed(seed)
    policy, data = make_policy("mp1")
    gen = torch.Generator().manual_seed(seed)
    mu = torch.tensor([0.3, -0.5])
    s = torch.tensor([0.2, 0.05])
    obs = {k: v[:1].repeat(64, *([1] * (v.dim() - 1))) for k, v in data.items()}
    lo, hi = data["action"].amin((0, 1)), data["action"].amax((0, 1))

    def batch(_i):  # actions in data units whose normalised values are N(mu, s^2)
        norm = mu + s * torch.randn(64, SHAPES.horizon, SHAPES.action_dim, generator=gen)
        return {**obs, "action": lo + (norm + 1) / 2 * (hi - lo)}

    train(policy, batch, steps)
    policy.eval()
    with torch.no_grad():
        cond = policy.encode(obs)[:1].repeat(2048, 1)
        z = torch.randn(2048, SHAPES.horizon, SHAPES.action_dim, generator=gen)
        u = u_one_step(policy, cond, z)
        exact = z - mu - s * z
        samples = z - u
    return {
        "u_rel_err": ((u - exact).norm() / exact.norm()).item(),
        "mean_err": (samples.mean(0) - mu).abs().mean().item(),
        "std_ratio": (samples.std(0) / s).mean().item(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args()
    torch.set_num_threads(1)
    for seed in args.seeds:
        o = overfit_case(seed, args.steps)
        print(
            f"seed {seed} overfit: error drop 1 step {o['drop_1']:.1f}x, 2 steps "
            f"{o['drop_2']:.1f}x, 4 steps {o['drop_4']:.1f}x; z - u(z,0,1): std over z "
            f"{o['resid_std_over_z']:.3f}, bias {o['resid_bias']:.3f}; |du/dz - I| / sqrt(d) "
            f"{o['jacobian_rel_dev']:.3f}"
        )
        g = gaussian_case(seed, args.steps)
        print(
            f"seed {seed} gaussian: |u - u*| / |u*| {g['u_rel_err']:.3f}; one-step samples "
            f"mean error {g['mean_err']:.3f}, std / true std {g['std_ratio']:.2f}"
        )


if __name__ == "__main__":
    main()
