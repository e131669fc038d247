"""Time one MP1 training step against a plain flow-matching step on the same U-Net, side by
side in one run, and print the ratios (the JVP should cost at most ~1.7x a forward+backward)."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import torch

from mp1bench.evaluate import time_calls
from mp1bench.interface import Shapes
from mp1bench.policies.mp1 import MP1Config, MP1Policy

SIZES = {"cpu": (64, 128, 256), "paper": (512, 1024, 2048)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--size", choices=sorted(SIZES), default="cpu")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--points", type=int, default=128)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    shapes = Shapes(num_points=args.points, agent_pos_dim=9, action_dim=4)
    base = MP1Config(down_dims=SIZES[args.size])
    variants = {
        "mp1 (default: JVP + CFG pass + dispersive)": base,
        "mp1 JVP only (w=1, no dispersive)": dataclasses.replace(
            base, cfg_scale=1.0, dispersive=False
        ),
    }
    policies = {k: MP1Policy(c, shapes).to(device) for k, c in variants.items()}
    plain = policies["mp1 JVP only (w=1, no dispersive)"]
    b = args.batch
    batch = {
        "point_cloud": torch.randn(b, 2, args.points, 3, device=device),
        "agent_pos": torch.randn(b, 2, 9, device=device),
        "action": torch.rand(b, 4, 4, device=device) * 2 - 1,
    }

    def mp1_step(policy):
        def step():
            policy.zero_grad(set_to_none=True)
            loss, _ = policy.compute_loss(batch)
            loss.backward()

        return step

    def fm_step():
        plain.zero_grad(set_to_none=True)
        x = batch["action"]
        cond = plain.encode(batch)
        e = torch.randn_like(x)
        t = torch.rand(b, device=device)
        z = (1 - t[:, None, None]) * x + t[:, None, None] * e
        u = plain.net(z, torch.stack([t, t], -1), cond)
        ((u - (e - x)) ** 2).mean().backward()

    fns = {"plain flow matching (forward + backward)": fm_step}
    fns.update({k: mp1_step(p) for k, p in policies.items()})
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(args.reps):  # alternate so that drift hits every variant alike
        for k, fn in fns.items():
            times[k].extend(time_calls(fn, device, warmup=1, reps=1))
    ref = np.median(times["plain flow matching (forward + backward)"])
    n_params = sum(p.numel() for p in plain.unet.parameters()) / 1e6
    print(
        f"U-Net {SIZES[args.size]} ({n_params:.1f}M), batch {b}, {args.points} points, "
        f"{args.threads} threads, device {device}"
    )
    print(f"{'variant':48s} {'median ms':>10s} {'ratio':>7s}")
    for k, v in times.items():
        print(f"{k:48s} {np.median(v):10.1f} {np.median(v) / ref:7.2f}")


if __name__ == "__main__":
    main()
