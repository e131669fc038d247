"""Frozen dataclass configs, `key=value` overrides type-checked through OmegaConf structured
configs, canonical JSON, and the stable run_id of a run spec."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from mp1bench.checks import check_choice as check_choice  # re-exported: the plugin API
from mp1bench.checks import check_keys as check_keys
from mp1bench.checks import check_positive as check_positive
from mp1bench.checks import check_range as check_range
from mp1bench.checks import check_type as check_type
from mp1bench.checks import did_you_mean as did_you_mean
from mp1bench.errors import UserError

T = TypeVar("T")

TRAIN_VERSION = 3
"""Version of the shared training and evaluation code, part of every run id. History:
1: first landing; 2: the released EMA warm-up (decay 0 for updates 0 and 1, then 1 - k^-0.75),
the released normaliser on near-constant dimensions (shifted by the minimum); 3: evaluation
noise from a generator per episode seeded from its env seed (not the global torch RNG),
episodes stop at their success under the any rule; the evaluation envs of a batched evaluation
(eval_batch > 1) are seeded seed, seed + 2, ...; fused AdamW (fused_optimizer)."""

INFERENCE_ONLY = {"inference_only": True}
"""Field metadata: the field changes only sampling, so it is left out of the run_id."""

ID_IF_SET = {"id_if_set": True}
"""Field metadata: the field is part of the run_id only when it differs from its default (a
setting added after runs were recorded leaves their run ids as they are)."""

FINAL_FIRST_EPISODE = 10_000
"""The first episode index of the final-weights evaluation (train.final_episodes): the
periodic evaluations use episodes 0 .. eval_episodes - 1, so these seeds are held out of the
top-5 selection."""

PRECISIONS = ("fp32", "tf32", "bf16")
"""The values of train.precision (mp1bench.nn.precision applies them)."""


def load_named_toml(kind: str, name: str, folder: Path) -> tuple[Path, dict[str, Any]]:
    """Return (path, data) of the built-in `<folder>/<name>.toml` or of the file `name` if it
    ends in .toml. Raises UserError naming the known ones, or the TOML error."""
    path = Path(name) if name.endswith(".toml") else folder / f"{name}.toml"
    if path.is_dir():
        raise UserError(f"{kind} {path} is a folder, not a TOML file")
    if not path.exists():
        raise UserError(did_you_mean(kind, name, [p.stem for p in folder.glob("*.toml")]))
    if not path.is_file():  # a FIFO or device would block the read
        raise UserError(f"{kind} {path} is not a regular file")
    try:
        return path, tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{kind} {path} is not valid TOML: {exc}") from exc
    except OSError as exc:
        raise UserError(f"cannot read {kind} {path}: {exc.strerror or exc}") from exc


def parse_overrides(items: Iterable[str]) -> list[tuple[str, str]]:
    """Split `key=value` strings; raise UserError for an item without '=' or with an empty key."""
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"override {item!r} is not of the form key=value")
        pairs.append((key.strip(), value))
    return pairs


def apply_overrides(base: T, overrides: Iterable[str] | Mapping[str, Any], what: str = "") -> T:
    """Return a copy of the dataclass instance `base` with overrides applied and type-checked.

    `overrides` is a list of `key=value` strings (values parsed as YAML, as OmegaConf does) or a
    mapping of dotted keys to values. Raises UserError (one line) for an unknown key or a value
    of the wrong type; `what` names the config in the message.
    """
    if isinstance(overrides, Mapping):
        updates = [({k: _plain(v)}, f"{k}={v}") for k, v in overrides.items()]
    else:
        updates = [
            (OmegaConf.from_dotlist([f"{k}={v}"]), f"{k}={v}")
            for k, v in parse_overrides(overrides)
        ]
    if not updates:
        return base
    name = what or type(base).__name__
    cfg = OmegaConf.structured(base)
    OmegaConf.set_readonly(cfg, False)
    try:  # all at once (fast); on an error, one by one to name the culprit
        cfg = OmegaConf.merge(cfg, *[u for u, _ in updates])
    except OmegaConfBaseException:
        for update, label in updates:
            cfg = _merge_one(base, cfg, update, label, name)
    try:
        out = OmegaConf.to_object(cfg)
    except OmegaConfBaseException as exc:
        raise UserError(f"bad config for {name}: {str(exc).splitlines()[0]}") from exc
    for f in dataclasses.fields(out):  # type: ignore[arg-type]
        value = getattr(out, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise UserError(f"{name}.{f.name}={value} must be a finite number")
    return out  # type: ignore[return-value]


def _merge_one(base: Any, cfg: Any, update: Any, label: str, name: str) -> Any:
    try:
        return OmegaConf.merge(cfg, update)
    except ConfigKeyError as exc:
        key = label.partition("=")[0]
        names = [f.name for f in dataclasses.fields(base)]
        raise UserError(did_you_mean(f"key for {name}", key, names)) from exc
    except OmegaConfBaseException as exc:
        reason = getattr(exc, "msg", None) or str(exc)
        reason = reason.splitlines()[0].replace("'$VALUE' of type '$VALUE_TYPE'", "")
        raise UserError(f"bad value in override {label!r} for {name}: {reason}") from exc


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def to_dict(obj: Any) -> Any:
    """Return plain JSON-able data (dicts, lists, numbers, strings) for dataclasses and tuples."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_dict(v) for v in obj]
    return obj


def training_dict(obj: Any) -> Any:
    """Return `to_dict(obj)` without the fields marked INFERENCE_ONLY, nor those marked
    ID_IF_SET that hold their default (recursively)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: training_dict(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not f.metadata.get("inference_only") and not _unset(obj, f)
        }
    return to_dict(obj)


def _unset(obj: Any, f: dataclasses.Field) -> bool:
    """Return True for an ID_IF_SET field of `obj` that holds its default."""
    if not f.metadata.get("id_if_set"):
        return False
    default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return to_dict(getattr(obj, f.name)) == to_dict(default)


def canonical_json(data: Any) -> str:
    """Return JSON with sorted keys and no spaces: the same data always gives the same text."""
    return json.dumps(to_dict(data), sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation, data and evaluation-schedule settings shared by every policy."""

    epochs: int = 1000
    batch_size: int = 128
    lr: float = 1e-4
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    fused_optimizer: bool = True  # torch's fused AdamW (equal to rounding, not bitwise)
    # fp32 | tf32 (TF32 matmuls and convolutions, GPUs from Ampere on) | bf16 (autocast for the
    # nets; targets and losses in fp32); TF32 is off unless asked; in the run id when not fp32
    precision: str = field(default="fp32", metadata=ID_IF_SET)
    warmup_steps: int = 500
    schedule_epochs: int = 0  # cosine schedule length in epochs; 0 means `epochs`
    ema_power: float = 0.75
    ema_max: float = 0.9999
    n_demos: int = 10
    demo_seed: int = 0  # every training seed uses the same demos, as the paper does
    num_points: int = 512
    horizon: int = 4
    n_obs_steps: int = 2
    n_action_steps: int = 3  # actions executed per chunk
    # windows run past an episode's end by pad_after steps (edge-padded); -1: n_action_steps - 1
    # as DP3 (MP1's and FlowPolicy's releases set 3 through their train_defaults)
    pad_after: int = -1
    val_ratio: float = 0.0  # share of demo episodes held out of training (DP3: at least one)
    eval_every: int = 200
    # the epochs evaluated, listed (e.g. dense early, sparse late); empty: every eval_every
    eval_epochs: tuple[int, ...] = field(default=(), metadata=ID_IF_SET)
    eval_last: bool = True  # also evaluate the last epoch when it is not a multiple of eval_every
    eval_episodes: int = 20
    # evaluation episodes run in lockstep with one batched policy call per chunk; part of the
    # run id, as a batched call is not bitwise a batch-1 call (about 1e-6 apart); 1: sequential
    eval_batch: int = 1
    # after training, the final EMA weights on this many held-out episodes (episode indices
    # from FINAL_FIRST_EPISODE: env seeds no periodic evaluation uses, the same for every
    # method), recorded as the variant "final<N>"; 0: none (the paper's protocol has none)
    final_episodes: int = field(default=0, metadata=ID_IF_SET)
    episode_length: int = 0  # evaluation episode length; 0: the task's own (catalogue)
    # "task": the task's rule on every step; "released": the released runners' view, which sees
    # only the last n_obs_steps steps of each chunk ("any" tasks: success if any chunk's tail
    # has one; "final" tasks: the mean over the last chunk's tail, so 0, 0.5 or 1)
    success_rule: str = "task"
    ckpt_every: int = 50
    # also checkpoint at the end of an epoch once this many minutes passed since the last
    # checkpoint (0: by epochs only); one ckpt.pt is kept, replaced atomically
    ckpt_every_min: float = field(default=0.0, metadata=INFERENCE_ONLY)
    # evaluation envs stepped in this many worker processes (1: in this process); the
    # per-episode results are the same either way
    eval_workers: int = field(default=1, metadata=INFERENCE_ONLY)
    num_threads: int = 0  # 0 leaves torch's default
    device: str = field(default="auto", metadata=INFERENCE_ONLY)
    # evaluation's predict_action: plain | fast (noise buffer) | compile (fast + torch.compile,
    # 0.8x on CPU at cpu size, outputs within 1e-6) | graph (fast + CUDA graph, CUDA only)
    inference_path: str = field(default="plain", metadata=INFERENCE_ONLY)
    # mirror losses and evaluations to none | tensorboard | wandb (none: $MP1BENCH_LOGGER)
    logger: str = field(default="none", metadata=INFERENCE_ONLY)
    # save the first K episodes of each evaluation as GIFs (RGB beside the cloud) in the run's
    # records folder, videos/; 0 (the default) renders no colour image at all
    eval_video: int = field(default=0, metadata=INFERENCE_ONLY)

    def __post_init__(self) -> None:
        for name in (
            "epochs",
            "batch_size",
            "n_demos",
            "num_points",
            "horizon",
            "n_obs_steps",
            "eval_batch",
            "eval_every",
            "eval_episodes",
            "ckpt_every",
            "n_action_steps",
        ):
            if getattr(self, name) < 1:
                raise UserError(f"train.{name}={getattr(self, name)} must be at least 1")
        check_positive("train", "lr", self.lr)
        check_positive("train", "ema_power", self.ema_power)
        for name in ("weight_decay", "warmup_steps", "schedule_epochs", "demo_seed"):
            check_positive("train", name, getattr(self, name), strict=False)
        for name in ("num_threads", "eval_video", "ckpt_every_min"):
            check_positive("train", name, getattr(self, name), strict=False)
        if self.eval_workers < 1:
            raise UserError(f"train.eval_workers={self.eval_workers} must be at least 1")
        check_range("train", "ema_max", self.ema_max, 0.0, 1.0, open_hi=True)
        if len(self.betas) != 2:
            raise UserError(f"train.betas={list(self.betas)} must be two numbers")
        for beta in self.betas:
            check_range("train", "betas", beta, 0.0, 1.0, open_hi=True)
        if self.n_obs_steps - 1 + self.n_action_steps > self.horizon:
            raise UserError(
                f"train.n_action_steps={self.n_action_steps} does not fit: executed actions start"
                f" at n_obs_steps-1={self.n_obs_steps - 1} of horizon {self.horizon}"
            )
        if not -1 <= self.pad_after < self.horizon:
            raise UserError(f"train.pad_after={self.pad_after} must lie in [-1, horizon - 1]")
        listed = list(self.eval_epochs)
        if listed != sorted(set(listed)) or any(not 0 <= e <= self.epochs for e in listed):
            raise UserError(
                f"train.eval_epochs={listed} must be increasing epochs in [0, {self.epochs}]"
            )
        check_range("train", "val_ratio", self.val_ratio, 0.0, 0.99)
        check_range("train", "episode_length", self.episode_length, 0, 10**6)
        check_range("train", "final_episodes", self.final_episodes, 0, 10**6)
        check_choice("train", "success_rule", self.success_rule, ("task", "released"))
        check_choice("train", "device", self.device, ("auto", "cpu", "cuda"))
        check_choice("train", "precision", self.precision, PRECISIONS)
        check_choice(
            "train", "inference_path", self.inference_path, ("plain", "fast", "compile", "graph")
        )
        check_choice("train", "logger", self.logger, ("none", "tensorboard", "wandb"))

    @property
    def pad_after_steps(self) -> int:
        """Return the sampler's pad_after (resolving -1 to n_action_steps - 1)."""
        return self.n_action_steps - 1 if self.pad_after < 0 else self.pad_after


def eval_epochs(cfg: TrainConfig) -> list[int]:
    """Return the epochs evaluated: those `eval_epochs` lists, or if it is empty 0, eval_every,
    2 eval_every, ...; and with `eval_last` the last one too.

    Epoch indices run from 0 to `cfg.epochs` inclusive: epochs=1000 evaluates 0, 200, ...,
    1000 (six evaluations at paper scale); the released code's loop (epochs=1004, eval_last
    off) evaluates the same six epochs and trains four more.
    """
    every = max(1, cfg.eval_every)
    epochs = set(cfg.eval_epochs) or set(range(0, cfg.epochs + 1, every))
    return sorted(epochs | {cfg.epochs} if cfg.eval_last else epochs)


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run; its canonical JSON hashes to the run's folder name.

    `versions` holds the code versions its numbers depend on (the method's, the suite's, the
    training loop's), `task_settings` the task's catalogue row as observed (camera, crop box,
    agent_pos definition, episode length, success rule, ...): a changed camera or a bumped
    method version gives a new run id, so old runs are never resumed as new ones.
    """

    method: str
    task: str
    seed: int
    profile: str
    policy: Mapping[str, Any]
    train: Mapping[str, Any]
    versions: Mapping[str, int] = field(default_factory=dict)
    task_settings: Mapping[str, Any] = field(default_factory=dict)

    def canonical(self) -> str:
        """Return the canonical JSON of the spec."""
        return canonical_json(self)

    @property
    def run_id(self) -> str:
        """Return the first 12 hex digits of the sha256 of the canonical JSON."""
        return hashlib.sha256(self.canonical().encode()).hexdigest()[:12]


def make_spec(
    method: str,
    task: str,
    seed: int,
    profile: str,
    policy_cfg: Any,
    train_cfg: TrainConfig,
    versions: Mapping[str, int] | None = None,
    task_settings: Mapping[str, Any] | None = None,
) -> RunSpec:
    """Return the RunSpec of resolved configs, leaving inference-only fields out of its hash."""
    return RunSpec(
        method=method,
        task=task,
        seed=int(seed),
        profile=profile,
        policy=training_dict(policy_cfg),
        train=training_dict(train_cfg),
        versions=dict(versions or {}),
        task_settings=to_dict(dict(task_settings or {})),
    )
