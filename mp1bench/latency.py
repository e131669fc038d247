"""Inference latency of the policies, measured so that it can be trusted.

`measure_latency` times `predict_action` (encoder, sampler loop, unnormalisation: everything a
controller waits for) of several methods side by side: warm-up calls, device synchronisation
around every timed call, many repetitions, the methods alternated (in a rotating order) within
each repetition so that drift in the machine's load hits all of them alike. It reports median
and interquartile range, the U-Net's forward alone, NFE and parameter counts, and optionally
one training step (from which `runner.cost.estimate_sweep_cost` works out what a sweep costs).
Its rows are drawn as Markdown by `report.tables.latency_markdown`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np
import torch

from mp1bench import profiles, registry
from mp1bench.errors import UserError
from mp1bench.evaluate import time_calls
from mp1bench.host import device_name as device_name  # re-exported
from mp1bench.interface import Batch, Shapes
from mp1bench.nn.normalizer import MinMaxNormalizer

#: Batch of one timed training step per size (the profiles' batch sizes).
TRAIN_BATCH = {"paper": 128, "cpu": 32, "smoke": 32}

#: Columns of every row `measure_latency` returns, in table order.
COLUMNS = (
    "method",  # registry name
    "size",  # profile whose policy sizes were used ("cpu", "paper", ...)
    "device",  # "cpu" or "cuda"
    "device_name",  # the CPU model or GPU name the numbers were measured on
    "threads",  # torch intra-op threads
    "batch",  # observations per predict_action call
    "fast",  # the fast inference path was enabled
    "nfe",  # policy.nfe: network evaluations per call
    "params_m",  # parameters of the whole policy, millions
    "unet_params_m",  # parameters of the U-Net alone, millions
    "median_ms",  # predict_action wall time, median over reps
    "iqr_ms",  # its interquartile range (q3 - q1)
    "q1_ms",
    "q3_ms",
    "unet_ms",  # one U-Net forward at batch 1, median
    "unet_iqr_ms",
    "reps",  # timed predict_action calls per method
    "train_step_ms",  # compute_loss + backward, median (None without train=True)
    "train_batch",  # batch of the timed training step (None without train=True)
)


def policy_config(
    method: str, size: str, overrides: Mapping[str, Mapping[str, Any]] | None = None
) -> Any:
    """Return the policy config of `method` at profile `size`'s sizes (`profiles.policy_config`),
    then `overrides` in the profile's form ({"all": {...}, method: {...}})."""
    return profiles.policy_config(method, size, overrides)


def build_policy(
    method: str,
    shapes: Shapes,
    size: str = "cpu",
    device: torch.device | str = "cpu",
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    seed: int = 0,
) -> Any:
    """Return `method`'s policy at `size`, on `device`, in eval mode, with a normaliser fit on
    random data of `shapes` (untrained weights: latency does not depend on them)."""
    torch.manual_seed(seed)
    cls = registry.get_policy_class(method)
    policy = cls(policy_config(method, size, overrides), shapes)
    g = torch.Generator().manual_seed(seed)
    policy.set_normalizer(
        MinMaxNormalizer.fit(
            {
                "point_cloud": torch.randn(64, shapes.num_points, 3, generator=g),
                "agent_pos": torch.randn(64, shapes.agent_pos_dim, generator=g),
                "action": torch.rand(64, shapes.action_dim, generator=g) * 2 - 1,
            }
        )
    )
    return policy.to(device).eval()


def random_batch(
    shapes: Shapes, b: int, device: torch.device | str, actions: bool = False, seed: int = 0
) -> Batch:
    """Return a random observation window (and action sequences when `actions`) of batch b."""
    g = torch.Generator().manual_seed(seed)
    to = shapes.n_obs_steps
    batch = {
        "point_cloud": torch.randn(b, to, shapes.num_points, 3, generator=g),
        "agent_pos": torch.randn(b, to, shapes.agent_pos_dim, generator=g),
    }
    if actions:
        batch["action"] = torch.rand(b, shapes.horizon, shapes.action_dim, generator=g) * 2 - 1
    return {k: v.to(device) for k, v in batch.items()}


def count_net_calls(policy: Any, obs: Batch) -> int:
    """Return how many times one `policy.predict_action(obs)` calls `policy.unet` (a forward
    hook counts them: the measured NFE)."""
    calls = 0

    def hook(*_: Any) -> None:
        nonlocal calls
        calls += 1

    handle = policy.unet.register_forward_hook(hook)
    try:
        policy.predict_action(obs)
    finally:
        handle.remove()
    return calls


def _n_params(module: torch.nn.Module) -> float:
    return sum(p.numel() for p in module.parameters()) / 1e6


def _unet_call(policy: Any, device: torch.device) -> Callable[[], Any]:
    """Return a call of the U-Net alone at batch 1 (random sample, times and condition)."""
    s = policy.shapes
    sample = torch.randn(1, s.horizon, s.action_dim, device=device)
    n_times = getattr(policy, "n_times", 1)
    times = torch.rand(1, n_times, device=device) if n_times > 1 else torch.rand(1, device=device)
    cond = torch.randn(1, policy.encoder.out_dim, device=device)

    def call() -> Any:
        with torch.inference_mode():
            return policy.net(sample, times, cond)

    return call


def _train_call(policy: Any, batch: Batch) -> Callable[[], None]:
    def step() -> None:
        policy.zero_grad(set_to_none=True)
        loss, _ = policy.compute_loss(batch)
        loss.backward()

    return step


def alternate(
    fns: Mapping[str, Callable[[], Any]], device: torch.device, warmup: int, reps: int
) -> dict[str, np.ndarray]:
    """Return reps times (ms) of each fn, timed one call at a time in a rotating order."""
    for fn in fns.values():
        time_calls(fn, device, warmup=warmup, reps=0)
    keys = list(fns)
    times: dict[str, list[float]] = {k: [] for k in keys}
    for i in range(reps):
        for j in range(len(keys)):
            k = keys[(i + j) % len(keys)]
            times[k].extend(time_calls(fns[k], device, warmup=0, reps=1))
    return {k: np.asarray(v) for k, v in times.items()}


def measure_latency(
    methods: Iterable[str],
    size: str = "cpu",
    device: str | torch.device = "cpu",
    batch: int = 1,
    warmup: int = 5,
    reps: int = 50,
    fast: bool = False,
    train: bool = False,
    num_points: int = 512,
    agent_pos_dim: int = 9,
    action_dim: int = 4,
    policy_overrides: Mapping[str, Mapping[str, Any]] | None = None,
    cuda_graph: bool | None = None,
    compile: bool = False,
    train_batch: int | None = None,
    train_reps: int | None = None,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Return one row per method (keys: COLUMNS) of latency measured side by side.

    Each method's policy is built at profile `size`'s policy sizes (then `policy_overrides`,
    {"all": {...}, method: {...}}), with a normaliser fit on random data. `predict_action` at
    `batch` observations and the U-Net alone at batch 1 are timed after `warmup` calls, `reps`
    times each, alternating the methods within every repetition. `fast=True` enables each
    policy's fast inference path (noise buffer; `cuda_graph`, default True on CUDA; `compile`:
    torch.compile). `train=True` also times one training step (compute_loss + backward,
    including MP1's JVP) at `train_batch` (default TRAIN_BATCH[size], else 32), `train_reps`
    times (default max(3, reps // 10)).
    """
    methods = list(methods)
    device = torch.device(device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UserError(f"device {device} asked for, but torch sees no CUDA device")
    shapes = Shapes(num_points=num_points, agent_pos_dim=agent_pos_dim, action_dim=action_dim)
    policies = {m: build_policy(m, shapes, size, device, policy_overrides, seed) for m in methods}
    obs = random_batch(shapes, batch, device, seed=seed)
    if fast:
        graph = device.type == "cuda" if cuda_graph is None else cuda_graph
        for p in policies.values():
            p.enable_fast_inference(
                batch, device, cuda_graph=graph, compile=compile, obs_example=obs
            )
    times = alternate(_inference_calls(policies, obs, device), device, warmup, reps)
    tb = train_batch or TRAIN_BATCH.get(size, 32)
    data = random_batch(shapes, tb, device, actions=True, seed=seed) if train else None
    train_times = _train_times(policies, data, device, train_reps or max(3, reps // 10))
    where = _where(size, device, batch, fast)
    rows = []
    for m, p in policies.items():
        step = train_times.get(m)
        rows.append(_row(m, p, times, where, step, tb if train else None))
        if fast:
            p.disable_fast_inference()
    return rows


def _where(size: str, device: torch.device, batch: int, fast: bool) -> dict[str, Any]:
    """Return the columns that say how a latency row was measured."""
    return {
        "size": size,
        "device": device.type,
        "device_name": device_name(device),
        "threads": torch.get_num_threads(),
        "batch": batch,
        "fast": bool(fast),
    }


def _inference_calls(
    policies: dict[str, Any], obs: Batch, device: torch.device
) -> dict[str, Callable[[], Any]]:
    """Return the timed calls of each method: predict_action at `obs` and its U-Net alone."""
    fns: dict[str, Callable[[], Any]] = {}
    for m, p in policies.items():
        fns[f"{m}/predict"] = lambda p=p: p.predict_action(obs)
        fns[f"{m}/unet"] = _unet_call(p, device)
    return fns


def _train_times(
    policies: dict[str, Any], data: Batch | None, device: torch.device, reps: int
) -> dict[str, np.ndarray]:
    """Return {method: ms of one training step} timed alternately (none without `data`)."""
    if data is None:
        return {}
    for p in policies.values():
        p.train()
    steps = {m: _train_call(p, data) for m, p in policies.items()}
    times = alternate(steps, device, 1, reps)
    for p in policies.values():
        p.zero_grad(set_to_none=True)
        p.eval()
    return times


def _row(
    method: str,
    policy: Any,
    times: dict[str, np.ndarray],
    where: dict[str, Any],
    train_ms: np.ndarray | None,
    train_batch: int | None,
) -> dict[str, Any]:
    """Return one row (keys: COLUMNS) of a method's timed calls."""
    t, u = times[f"{method}/predict"], times[f"{method}/unet"]
    q1, med, q3 = np.percentile(t, [25, 50, 75])
    uq1, umed, uq3 = np.percentile(u, [25, 50, 75])
    return {
        "method": method,
        **where,
        "nfe": int(policy.nfe),
        "params_m": _n_params(policy),
        "unet_params_m": _n_params(policy.unet),
        "median_ms": float(med),
        "iqr_ms": float(q3 - q1),
        "q1_ms": float(q1),
        "q3_ms": float(q3),
        "unet_ms": float(umed),
        "unet_iqr_ms": float(uq3 - uq1),
        "reps": int(len(t)),
        "train_step_ms": float(np.median(train_ms)) if train_ms is not None else None,
        "train_batch": train_batch,
    }
