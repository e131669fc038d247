"""Where a run's files live. Its records (spec.json, evals.jsonl, evals/<variant>.jsonl,
summary.json, error.json, where.jsonl, train_log.jsonl) live in <root>/records/<run_id>/, a
folder meant to be committed; its weights (ckpt.pt, final.pt), lock and logger files in
<root>/runs/<run_id>/, which is not. Every write goes through `mp1bench.files` (atomic)."""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from mp1bench.errors import UserError
from mp1bench.files import read_jsonl
from mp1bench.project import default_root


def results_root(root: str | Path | None = None) -> Path:
    """Return the results root: `root`, else $MP1BENCH_RESULTS, else the project's results/."""
    return default_root("results", "MP1BENCH_RESULTS", root)


def no_records_note(root: str | Path | None = None) -> str | None:
    """Return a one-line note when the results root holds no records folder at all (a command
    run outside the project, or a mistyped --results), else None."""
    base = results_root(root)
    if (base / RECORDS).is_dir():
        return None
    return (
        f"no run records under {base.resolve()}/{RECORDS}: nothing has run here yet, or the "
        "results are elsewhere (--results or MP1BENCH_RESULTS)"
    )


RUN_ID = re.compile(r"[0-9a-f]{12}")
"""What a run id looks like: the first 12 hex digits of its spec's sha256."""


def weights_owner(data: dict[str, Any]) -> str | None:
    """Return the run id that final weights `data` belong to: their `run_id` (written from
    weights schema 2 on), else their spec's hash; None when they hold neither."""
    owner = data.get("run_id")
    if isinstance(owner, str):
        return owner
    if not isinstance(data.get("spec"), dict):
        return None
    from mp1bench.config import RunSpec

    try:
        return RunSpec(**data["spec"]).run_id
    except (TypeError, ValueError):  # a spec of unknown fields: nothing to compare
        return None


def check_weights_owner(data: dict[str, Any], run_id: str, path: Path) -> None:
    """Raise UserError (one line) when the final weights `data` read from `path` belong to a
    run other than `run_id` (weights copied from another seed, method or task)."""
    owner = weights_owner(data)
    if owner is None or owner == run_id:
        return
    spec: dict[str, Any] = data["spec"] if isinstance(data.get("spec"), dict) else {}
    what = ", ".join(f"{k} {spec[k]}" for k in ("method", "task", "seed") if k in spec)
    raise UserError(
        f"{path} holds run {owner}'s weights{f' ({what})' if what else ''}, not run "
        f"{run_id}'s; move them away"
    )


RECORDS = "records"  # <root>/records/<run_id>/: what a report needs; committed
WEIGHTS = "runs"  # <root>/runs/<run_id>/: checkpoints, final weights, lock, logger files


@dataclass(frozen=True)
class RunDir:
    """The two folders of one run (its records and its weights) and the files in them."""

    path: Path  # the records folder
    weights: Path  # the weights folder

    @classmethod
    def of(cls, run_id: str, root: str | Path | None = None) -> RunDir:
        """Return the folders of `run_id` under <root>/records and <root>/runs."""
        base = results_root(root)
        return cls(base / RECORDS / run_id, base / WEIGHTS / run_id)

    spec = property(lambda self: self.path / "spec.json")
    evals = property(lambda self: self.path / "evals.jsonl")
    train_log = property(lambda self: self.path / "train_log.jsonl")
    summary = property(lambda self: self.path / "summary.json")
    error = property(lambda self: self.path / "error.json")
    where = property(lambda self: self.path / "where.jsonl")
    extra_evals = property(lambda self: self.path / "evals")
    ckpt = property(lambda self: self.weights / "ckpt.pt")
    final = property(lambda self: self.weights / "final.pt")

    @property
    def done(self) -> bool:
        """Return True when summary.json exists (the run finished)."""
        return self.summary.exists()

    def read_evals(self) -> list[dict[str, Any]]:
        """Return the in-training evaluation records, one per epoch (first record wins)."""
        seen: dict[int, dict[str, Any]] = {}
        for i, rec in enumerate(read_jsonl(self.evals)):
            epoch = rec.get("epoch") if isinstance(rec, dict) else None
            if not isinstance(epoch, int) or "success_rate" not in rec:
                raise UserError(f"{self.evals} line {i + 1} is not an evaluation record")
            seen.setdefault(epoch, rec)
        return [seen[e] for e in sorted(seen)]

    def save_checkpoint(self, state: dict[str, Any]) -> None:
        """Write a checkpoint atomically."""
        self._save(state, self.ckpt)

    def save_final(self, state: dict[str, Any]) -> None:
        """Write the final weights atomically."""
        self._save(state, self.final)

    def _save(self, state: dict[str, Any], path: Path) -> None:
        self.weights.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.weights, prefix=f".{path.stem}.", suffix=".tmp")
        os.close(fd)
        try:
            torch.save(state, tmp)
            os.replace(tmp, path)
        except (OSError, RuntimeError) as exc:  # a full disk: torch raises RuntimeError
            Path(tmp).unlink(missing_ok=True)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"cannot write {path} ({first}); is the disk full?") from exc
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def variant_error(self, variant: str) -> Path:
        """Return the file that records why inference-only variant `variant` failed."""
        return self.extra_evals / f"{variant}.error.json"

    def load_weights(self) -> dict[str, Any]:
        """Return final.pt (weights_only=True); raises UserError (one line) if unreadable or
        if it holds another run's weights."""
        try:
            data = torch.load(self.final, map_location="cpu", weights_only=True)
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"weights {self.final} are unreadable ({first}); delete them") from exc
        if not isinstance(data, dict) or "ema" not in data:
            raise UserError(f"{self.final} is not a run's final weights (no `ema`); delete it")
        check_weights_owner(data, self.path.name, self.final)
        return data

    def load_checkpoint(self) -> dict[str, Any] | None:
        """Return the last checkpoint (loaded with weights_only=True), or None if absent."""
        if not self.ckpt.exists():
            return None
        try:
            return torch.load(self.ckpt, map_location="cpu", weights_only=True)
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"checkpoint {self.ckpt} is unreadable ({first}); delete it") from exc
