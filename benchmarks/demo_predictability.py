"""How well does the full simulator state predict a demo set's actions on a demo it has not
seen? A small MLP is fit from the env's full low-dimensional state (Adroit: the env's own
observation; Meta-World: its 39-d state) to the expert's action on all but two demos of a
stored 10-demo set and scored on the two held out (5 folds): a supervised learnability test
with no perception, no generative model and no closed loop.

- `held-out R2`: 1 - mean squared error / variance of the actions, per joint, then the mean
  over joints that move: 1 is a perfect prediction, 0 no better than the mean action;
- `train R2`: the same on the demos it was fit to (what the net can fit at all);
- `ridge held-out R2`: a linear map (ridge, alpha 10 on standardised states) scored the same
  way: it cannot overfit as the MLP can, so it bounds how much of the action any smooth
  function of the state explains across demos.

The states come from replaying each stored episode's actions from `env.reset(seed)` (its
kept seed), which reproduces the stored agent_pos exactly (`replay error` says how closely).

    python benchmarks/demo_predictability.py --tasks door-open adroit-door-state adroit-hammer-state

Each store is the cpu profile's (10 demos, 128 points, seed 0), generated first if absent.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch


def replayed(task: str, n: int = 10, points: int = 128, seed: int = 0) -> tuple[list, float]:
    """Return ([(states (T, Ds), actions (T, Da)) per stored episode], the largest gap between
    a replayed and a stored agent_pos) for `task`'s demo store."""
    from mp1bench.data.demos import generate_demos
    from mp1bench.data.store import read_store
    from mp1bench.registry import find_task

    suite, info = find_task(task)
    store = read_store(generate_demos(info.name, n, points, seed, progress=False))
    env = suite.make_env(info.name, seed, points)
    episodes, gap = [], 0.0
    try:
        for i, env_seed in enumerate(store.attrs["seeds"]):
            episode = store.episode(i)
            obs, _ = env.reset(seed=int(env_seed))
            states = []
            for t, action in enumerate(episode["action"]):
                gap = max(gap, float(np.abs(obs["agent_pos"] - episode["agent_pos"][t]).max()))
                states.append(np.array(env.last_state, dtype=np.float32))
                obs = env.step(action)[0]
            episodes.append((np.stack(states), episode["action"]))
    finally:
        env.close()
    return episodes, gap


def _fit(x: np.ndarray, y: np.ndarray, steps: int = 3000, seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(),
        torch.nn.Linear(256, 256), torch.nn.ReLU(),
        torch.nn.Linear(256, y.shape[1]),
    )  # fmt: skip
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        idx = torch.randint(len(xt), (256,), generator=gen)
        loss = torch.nn.functional.mse_loss(net(xt[idx]), yt[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net


def _r2(net: torch.nn.Module, x: np.ndarray, y: np.ndarray, moving: np.ndarray) -> float:
    with torch.no_grad():
        pred = net(torch.as_tensor(x)).numpy()
    return float(np.mean(1.0 - ((pred - y) ** 2).mean(0)[moving]))  # y standardised: var 1


def _ridge_r2(x: np.ndarray, y: np.ndarray, xt: np.ndarray, yt: np.ndarray, moving) -> float:
    xb, xtb = np.c_[x, np.ones(len(x))], np.c_[xt, np.ones(len(xt))]
    w = np.linalg.solve(xb.T @ xb + 10.0 * np.eye(xb.shape[1]), xb.T @ y)
    return float(np.mean(1.0 - ((xtb @ w - yt) ** 2).mean(0)[moving]))


def predictability(episodes: list[tuple[np.ndarray, np.ndarray]], folds: int = 5) -> dict:
    """Return {"held-out R2", "train R2", "ridge held-out R2"}: means over `folds` folds of
    held-out demos."""
    states = np.concatenate([s for s, _ in episodes])
    actions = np.concatenate([a for _, a in episodes])
    mu, sd = states.mean(0), states.std(0) + 1e-6
    a_mu, a_sd = actions.mean(0), actions.std(0)
    moving = a_sd > 1e-6
    a_sd = np.where(moving, a_sd, 1.0)
    scaled = [((s - mu) / sd, (a - a_mu) / a_sd) for s, a in episodes]
    held, fit, ridge = [], [], []
    for k in range(folds):
        test = [e for i, e in enumerate(scaled) if i % folds == k]
        train = [e for i, e in enumerate(scaled) if i % folds != k]
        x, y = (np.concatenate([e[j] for e in train]).astype(np.float32) for j in (0, 1))
        xt, yt = (np.concatenate([e[j] for e in test]) for j in (0, 1))
        net = _fit(x, y, seed=k)
        held.append(_r2(net, xt.astype(np.float32), yt, moving))
        ridge.append(_ridge_r2(x, y, xt, yt, moving))
        fit.append(_r2(net, x, y, moving))
    return {
        "held-out R2": f"{np.mean(held):.2f}",
        "train R2": f"{np.mean(fit):.2f}",
        "ridge held-out R2": f"{np.mean(ridge):.2f}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["door-open", "adroit-door-state"])
    parser.add_argument("--out", type=Path, help="also write the Markdown table here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cols = ["held-out R2", "train R2", "ridge held-out R2"]
    lines = ["| task | demos | replay error | " + " | ".join(cols) + " |", "|---" * 6 + "|"]
    print("\n".join(lines))
    for task in args.tasks:
        episodes, gap = replayed(task)
        row: dict[str, Any] = predictability(episodes)
        values = " | ".join(row[c] for c in cols)
        lines.append(f"| {task} | {len(episodes)} | {gap:.1e} | {values} |")
        print(lines[-1], flush=True)
    if args.out:
        command = f"python benchmarks/demo_predictability.py --tasks {' '.join(args.tasks)}"
        args.out.write_text("\n".join(lines) + f"\n\n`{command}`\n")


if __name__ == "__main__":
    main()
