"""Where a run's files live, known only to the records layer. Its records (spec.json,
evals.jsonl, evals/<variant>.jsonl, summary.json, error.json, where.jsonl, train_log.jsonl)
live in <root>/records/<run_id>/, a folder meant to be committed; its weights (ckpt.pt,
final.pt), lock and logger files in <root>/runs/<run_id>/, which is not. Every write goes
through `mp1bench.files` (atomic)."""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from mp1bench.errors import UserError
from mp1bench.project import default_root
from mp1bench.records import weights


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


FINAL_WEIGHTS = "final.pt"
"""The final weights' file name in a run's weights folder (a user may point at either)."""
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
    final = property(lambda self: self.weights / FINAL_WEIGHTS)

    @property
    def done(self) -> bool:
        """Return True when summary.json exists (the run finished)."""
        return self.summary.exists()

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
        """Return final.pt (weights_only=True) after `weights.check`; raises UserError (one
        line) if unreadable, not final weights, or another run's."""
        return load_final(self.final, self.path.name)

    def variant_file(self, variant: str) -> Path:
        """Return the file of inference-only variant `variant`'s evaluation."""
        return self.extra_evals / f"{variant}.jsonl"

    def load_checkpoint(self) -> dict[str, Any] | None:
        """Return the last checkpoint (loaded with weights_only=True), or None if absent."""
        if not self.ckpt.exists():
            return None
        try:
            return torch.load(self.ckpt, map_location="cpu", weights_only=True)
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"checkpoint {self.ckpt} is unreadable ({first}); delete it") from exc


def load_final(path: Path, run_id: str | None = None) -> dict[str, Any]:
    """Return the final weights at `path` (weights_only=True), checked by `weights.check`
    (of run `run_id` when given); UserError (one line) when unreadable or not final weights."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"weights {path} are unreadable ({first}); delete them") from exc
    return weights.check(data, path, run_id)
