"""Policies rebuilt from their weights alone (the records' one format, `records.weights`: no
demos, experiment or profile at hand): `load_policy(path)` for a user's own loop,
`evaluate_weights` for `mp1bench eval`, and `reevaluate`, which records a finished run's
inference-only variant (an NFE, a number of DDIM steps) from its final weights."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from mp1bench import registry
from mp1bench.config import RunSpec
from mp1bench.devices import choose_device
from mp1bench.errors import UserError
from mp1bench.evaluate.evaluator import RunEvaluator
from mp1bench.interface import Shapes
from mp1bench.records import Evaluation, RunRecords
from mp1bench.records.layout import FINAL_WEIGHTS, RUN_ID, load_final


def weights_path(where: str | Path, results: str | Path | None = None) -> Path:
    """Return the final.pt meant by `where`: the file itself, a run's weights folder, or a run
    id under the results root. Raises UserError when there is none."""
    path = Path(where)
    if path.is_dir():
        path = path / FINAL_WEIGHTS
    elif not path.exists() and len(str(where)) == 12 and "/" not in str(where):
        path = RunRecords.of(str(where), results).weights_path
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
    if path.name == FINAL_WEIGHTS and RUN_ID.fullmatch(path.parent.name):
        return path.parent.name
    return None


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
    from mp1bench.profiles import configs_of, runtime_settings, split_inference_only

    path = weights_path(where, results)
    data = load_final(path, expected_run(where, path))
    spec = RunSpec(**data["spec"])
    cls = registry.get_policy_class(spec.method)
    made = dict(spec.versions).get("method", data.get("method_version"))
    if made is not None and made != getattr(cls, "version", 1):
        raise UserError(
            f"{path} holds {spec.method} version {made}; the installed {spec.method} is "
            f"version {cls.version}, whose numbers differ"
        )
    changes_training, _ = split_inference_only(list(runtime or []), cls, trained=True)
    if changes_training:
        raise UserError(
            f"{changes_training[0]!r} changes training; a trained run takes only runtime "
            f"settings ({', '.join(runtime_settings(cls))})"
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
    episodes: int | range | None = None,
    results: str | Path | None = None,
    out: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Return the evaluation record of a finished run's weights on its task, read from the
    weights alone: the run's own episodes, the first `episodes` of them (an int), or the
    episode indices `episodes` (a range: other ranges draw other, still odd, env seeds),
    under `runtime` settings; videos (eval_video=K) go under `out`. Nothing else is written."""
    policy, spec, cfg = load_run(where, runtime, results)
    if cfg.num_threads > 0:
        torch.set_num_threads(cfg.num_threads)
    device = choose_device(cfg.device)
    policy.to(device)
    if isinstance(episodes, int):
        if episodes < 1:
            raise UserError(f"--episodes {episodes} must be at least 1")
        cfg = dataclasses.replace(cfg, eval_episodes=episodes)
    records = Path(out) if out is not None else RunRecords.of(spec.run_id, results).path
    evaluator = RunEvaluator(spec, cfg, device, records, progress)
    seeds = evaluator.seeds(episodes) if isinstance(episodes, range) else None
    return {"run_id": spec.run_id, **evaluator.evaluate(policy, seeds=seeds)}


def reevaluate(
    spec: RunSpec,
    name: str,
    runtime: list[str],
    results: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Record inference-only variant `name` (its settings `runtime`, e.g. ["nfe=2"]) of the
    finished run `spec`: its final weights evaluated on the run's own episodes, appended to
    the run's variant records; an existing record (a run evaluates its experiments' variants
    when it finishes training) is returned instead. No demos are read. Raises UserError when
    the run has not finished or its weights are not on this machine."""
    records = RunRecords.of(spec.run_id, results)
    done = records.variant(name)
    if done is not None:
        return done.record()
    if not records.done:
        raise UserError(f"run {spec.run_id} has not finished; train it first")
    if not records.has_weights():
        raise UserError(
            f"run {spec.run_id} finished elsewhere: its weights {records.weights_path} are not here"
        )
    rec = evaluate_weights(spec.run_id, runtime, results=results, progress=progress)
    epochs = int(spec.train["epochs"])
    records.append_variant(name, Evaluation.of(rec, name=name, epoch=epochs))
    return records.variant(name).record()  # type: ignore[union-attr]
