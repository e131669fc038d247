"""Policies that load from their weights: `load_policy(path)` rebuilds a finished run's policy
from its final.pt alone (no demos, experiment or profile at hand), and `evaluate_weights`
re-evaluates it on its task (what `mp1bench eval` runs).

A final.pt holds the EMA weights (the normaliser is a buffer among them), the run spec (method,
task, seed, policy and train settings, code versions, the task's settings) and, from schema 1
on, the shapes and the whole policy config; weights written before that are rebuilt from the
spec (the shapes from its train settings and task settings). From schema 2 on it also holds
its `run_id` and `method_version`; weights found through a run id or a run's folder are
refused when they belong to another run (older weights: their spec's hash is compared)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from mp1bench import registry
from mp1bench.config import RunSpec
from mp1bench.errors import UserError
from mp1bench.interface import Shapes
from mp1bench.records.layout import RUN_ID, RunDir, check_weights_owner

WEIGHTS_SCHEMA = 2
"""Version of final.pt's layout: 1 adds `schema`, `shapes`, `policy_config` to `ema`, `spec`;
2 adds `run_id` and `method_version`."""


def weights_record(spec: RunSpec, policy: torch.nn.Module, pcfg: Any) -> dict[str, Any]:
    """Return what final.pt holds for `policy`, the EMA model of run `spec`."""
    from mp1bench.config import to_dict

    return {
        "schema": WEIGHTS_SCHEMA,
        "run_id": spec.run_id,
        "method_version": getattr(type(policy), "version", 1),
        "ema": {k: v.detach().cpu() for k, v in policy.state_dict().items()},  # CPU-loadable
        "spec": to_dict(spec),
        "shapes": dataclasses.asdict(policy.shapes),
        "policy_config": to_dict(pcfg),
    }


def weights_path(where: str | Path, results: str | Path | None = None) -> Path:
    """Return the final.pt meant by `where`: the file itself, a run's weights folder, or a run
    id under the results root. Raises UserError when there is none."""
    path = Path(where)
    if path.is_dir():
        path = path / "final.pt"
    elif not path.exists() and len(str(where)) == 12 and "/" not in str(where):
        path = RunDir.of(str(where), results).final
    if not path.is_file():
        raise UserError(
            f"no final weights at {path}: give a final.pt, a run's weights folder or the run id "
            "of a finished run on this machine"
        )
    return path


def expected_run(where: str | Path, path: Path) -> str | None:
    """Return the run id the weights at `path` must belong to: `where` itself when it is a run
    id, the name of the run folder holding final.pt, else None (a file anywhere else)."""
    if str(where) and RUN_ID.fullmatch(str(where)) and not Path(where).exists():
        return str(where)
    if path.name == "final.pt" and RUN_ID.fullmatch(path.parent.name):
        return path.parent.name
    return None


def _load(path: Path) -> dict[str, Any]:
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"weights {path} are unreadable ({first})") from exc
    if not isinstance(data, dict) or "ema" not in data or "spec" not in data:
        raise UserError(f"{path} is not a run's final weights (no `ema` and `spec`)")
    return data


def _shapes(data: dict[str, Any], spec: RunSpec, cfg: Any) -> Shapes:
    if "shapes" in data:
        return Shapes(**data["shapes"])
    settings = spec.task_settings
    return Shapes(
        num_points=cfg.num_points,
        agent_pos_dim=int(settings["agent_pos_dim"]),
        action_dim=int(settings["action_dim"]),
        horizon=cfg.horizon,
        n_obs_steps=cfg.n_obs_steps,
        n_action_steps=cfg.n_action_steps,
    )


def load_run(
    where: str | Path,
    runtime: list[str] | None = None,
    results: str | Path | None = None,
    device: str | torch.device = "cpu",
) -> tuple[torch.nn.Module, RunSpec, Any]:
    """Return (policy, spec, train config) of the finished run's weights at `where` (see
    weights_path), its inference-only settings changed by `runtime` (e.g. ["nfe=2"]). The
    policy is in eval mode on `device`. Raises UserError for unreadable weights or weights of
    another version of the method than the one installed."""
    from mp1bench.profiles import configs_of, split_inference_only

    path = weights_path(where, results)
    data = _load(path)
    expected = expected_run(where, path)
    if expected is not None:
        check_weights_owner(data, expected, path)
    spec = RunSpec(**data["spec"])
    cls = registry.get_policy_class(spec.method)
    made = dict(spec.versions).get("method", data.get("method_version"))
    if made is not None and made != getattr(cls, "version", 1):
        raise UserError(
            f"{path} holds {spec.method} version {made}; the installed {spec.method} is "
            f"version {cls.version}, whose numbers differ"
        )
    changes_training, _ = split_inference_only(list(runtime or []), cls)
    if changes_training:
        raise UserError(
            f"{changes_training[0]!r} changes training; a trained run takes only inference-only "
            "settings (nfe, ddim_steps, device, inference_path, eval_video)"
        )
    pcfg, cfg = configs_of(spec, runtime)
    policy = cls(pcfg, _shapes(data, spec, cfg))
    try:
        policy.load_state_dict(data["ema"])
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise UserError(f"{path} does not fit a {spec.method} policy: {first}") from exc
    return policy.to(device).eval(), spec, cfg


def load_policy(where: str | Path, device: str | torch.device = "cpu", **settings: Any) -> Any:
    """Return the policy of a finished run, ready for `predict_action(obs)` (obs: point_cloud
    (B, To, N, 3) and agent_pos (B, To, Ds) in env units; actions (B, n_action_steps, Da) in
    env units). `where` is a final.pt, a run's weights folder or a run id; `settings` are
    inference-only settings (e.g. nfe=2). The run's spec is at `policy.run_spec`."""
    runtime = [f"{k}={v}" for k, v in settings.items()]
    policy, spec, _ = load_run(where, runtime, device=device)
    policy.run_spec = spec
    return policy


def evaluate_weights(
    where: str | Path,
    runtime: list[str] | None = None,
    episodes: int | None = None,
    results: str | Path | None = None,
    out: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Return the evaluation record of a finished run's weights on its task: the run's own
    episodes (or the first `episodes` of its evaluation seeds), under `runtime` settings;
    videos (eval_video=K) go under `out`. Nothing else is written."""
    from mp1bench.evaluate.evaluator import RunEvaluator
    from mp1bench.train.steps import choose_device

    policy, spec, cfg = load_run(where, runtime, results)
    device = choose_device(cfg.device)
    policy.to(device)
    if episodes is not None:
        if episodes < 1:
            raise UserError(f"--episodes {episodes} must be at least 1")
        cfg = dataclasses.replace(cfg, eval_episodes=episodes)
    records = Path(out) if out is not None else RunDir.of(spec.run_id, results).path
    evaluator = RunEvaluator(spec, cfg, device, records, progress)
    return {"run_id": spec.run_id, **evaluator.evaluate(policy)}
