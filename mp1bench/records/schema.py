"""The typed records of a run, each read through one function that checks it and written
through one that versions it: an evaluation (with its episodes), an eval-only variant's
evaluation, the summary of a finished run. Records written before the schemas (version 0)
read the same way; a field of the wrong type, a missing one, or a success rate that does not
match its episodes is a corrupt record (UserError naming the file)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mp1bench.errors import UserError

SCHEMA = 1
"""Version of the records written now (0: records written before it, which carry none).
1: every record carries `schema` and `run_id`; a success step only for a success."""

NAN = float("nan")


def _number(rec: Mapping[str, Any], key: str, where: str, default: Any = None) -> Any:
    value = rec.get(key, default)
    if value is None or (isinstance(value, int | float) and not isinstance(value, bool)):
        return value
    raise UserError(f"{where}: {key} is {value!r}, not a number; the record is corrupt")


def _list(rec: Mapping[str, Any], key: str, where: str) -> tuple[Any, ...]:
    value = rec.get(key, [])
    if not isinstance(value, list | tuple):
        raise UserError(f"{where}: {key} is {value!r}, not a list; the record is corrupt")
    return tuple(value)


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of a run's weights: per episode its success (bool, or a float under the
    released rule's tail mean), env seed, first success step and steps run, plus timings.
    `name` is set for an inference-only variant's evaluation (evals/<name>.jsonl)."""

    epoch: int
    success: tuple[bool | float, ...]
    success_rate: float
    seeds: tuple[int, ...] = ()
    success_step: tuple[int | None, ...] = ()
    steps: tuple[int, ...] = ()
    step: int | None = None
    mean_reward: float = NAN
    nfe: int | None = None
    infer_ms_mean: float = NAN
    infer_ms_median: float = NAN
    infer_ms_iqr: float = NAN
    infer_ms_batch_median: float | None = None
    eval_s: float = 0.0
    inference_path: str = "plain"
    train_loss: float | None = None
    lr: float | None = None
    wall_s: float | None = None
    train_cpu_s: float | None = None  # CPU seconds in training epochs up to this evaluation
    videos: tuple[str, ...] = ()
    name: str | None = None
    reused: str | None = None
    run_id: str | None = None
    schema: int = 0

    @property
    def n(self) -> int:
        """Return the number of episodes."""
        return len(self.success)

    @property
    def k(self) -> int:
        """Return the number of successful episodes (a released-rule mean counts if > 0)."""
        return sum(bool(s) for s in self.success)

    @classmethod
    def read(cls, rec: Any, where: str) -> Evaluation:
        """Return the evaluation in record `rec` (a parsed JSON line; `where` names it in
        errors). A success step of an episode that is not a success is dropped (version 0
        records of "final" tasks carry the step of a mid-episode success)."""
        if not isinstance(rec, Mapping):
            raise UserError(f"{where} is not an evaluation record")
        epoch = rec.get("epoch")
        if not isinstance(epoch, int) or isinstance(epoch, bool) or "success_rate" not in rec:
            raise UserError(f"{where} is not an evaluation record (no epoch or success_rate)")
        success = _list(rec, "success", where)
        rate = _number(rec, "success_rate", where)
        if success and not math.isclose(sum(float(s) for s in success) / len(success), rate):
            raise UserError(
                f"{where}: success_rate {rate} does not match its {len(success)} episodes; "
                "the record is corrupt"
            )
        steps = _list(rec, "success_step", where)
        steps = tuple(s if ok else None for s, ok in zip(steps, success)) if success else steps
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in rec.items() if k in known}
        numbers = ("step", "nfe", "eval_s", "mean_reward", "train_loss", "lr", "wall_s")
        for key in (*numbers, "train_cpu_s"):
            _number(rec, key, where)
        values.update(
            success=success,
            success_step=steps,
            seeds=_list(rec, "seeds", where),
            steps=_list(rec, "steps", where),
            videos=_list(rec, "videos", where),
        )
        return cls(**values)

    def record(self) -> dict[str, Any]:
        """Return the JSON-able record (at the current schema), leaving out unset fields."""
        out = dataclasses.asdict(self)
        for key in ("name", "reused", "videos", "run_id"):
            if not out[key]:
                del out[key]
        if out["train_cpu_s"] is None:  # variants' re-evaluations, or an older checkpoint's run
            del out["train_cpu_s"]
        out["schema"] = SCHEMA
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def of(cls, rec: Mapping[str, Any], **fields: Any) -> Evaluation:
        """Return the evaluation of an evaluator's fresh record `rec` with `fields` set."""
        return cls.read({**rec, **fields}, "a new evaluation")


@dataclass(frozen=True)
class Summary:
    """summary.json of a finished run: what ran, its evaluations and scores, its cost."""

    run_id: str
    method: str
    task: str
    seed: int
    profile: str
    epochs: int
    steps: int
    eval_episodes: int
    eval_epochs: tuple[int, ...]
    success_rates: tuple[float, ...]
    top5_mean: float
    final: float
    best: float
    infer_ms_median: float = NAN
    nfe: int | None = None
    wall_s: float = NAN
    train_cpu_s: float | None = None  # CPU seconds of the training epochs (None: not counted)
    variants_s: float = 0.0
    n_params: int | None = None
    demo_digest: str = ""
    device: str = ""
    precision: str = "fp32"
    step_code: int = 1  # the training step's implementation (train.steps.STEP_CODE)
    finished_at: str = ""
    profile_deviations: tuple[str, ...] = ()
    variants: tuple[str, ...] = ()
    where: dict[str, Any] = field(default_factory=dict)
    policy_config: dict[str, Any] = field(default_factory=dict)
    train_config: dict[str, Any] = field(default_factory=dict)
    schema: int = 0

    @classmethod
    def read(cls, rec: Any, where: str) -> Summary:
        """Return the summary in `rec` (summary.json parsed); UserError for a corrupt one."""
        if not isinstance(rec, Mapping):
            raise UserError(f"{where} is not a run summary (got {type(rec).__name__})")
        required = [f.name for f in dataclasses.fields(cls) if _required(f)]
        missing = [k for k in required if k not in rec]
        if missing:
            raise UserError(f"{where} has no {', '.join(missing)}; the record is corrupt")
        for key in ("seed", "epochs", "steps", "eval_episodes", "top5_mean", "final", "best"):
            if _number(rec, key, where) is None:
                raise UserError(f"{where}: {key} is null; the record is corrupt")
        for key in (
            "infer_ms_median", "nfe", "wall_s", "train_cpu_s", "variants_s", "n_params",
            "step_code",
        ):  # fmt: skip
            _number(rec, key, where)
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in rec.items() if k in known}
        for key in ("eval_epochs", "success_rates", "profile_deviations", "variants"):
            values[key] = _list(rec, key, where)
        return cls(**values)

    def record(self) -> dict[str, Any]:
        """Return the JSON-able summary (at the current schema)."""
        out = {**dataclasses.asdict(self), "schema": SCHEMA}
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def _required(f: dataclasses.Field) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
