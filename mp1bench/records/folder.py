"""The files of a run besides its scored records, owned with them by `RunRecords` (this is its
base class): the failure record (error.json, and evals/<variant>.error.json), the log of where
it ran (where.jsonl), the lock, the checkpoint and the final weights, and the temporaries an
interrupted atomic write leaves behind. No module outside `mp1bench.records` opens a run's file
by name (tests/unit/records/test_ownership.py)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mp1bench.files import append_jsonl, read_json, write_json
from mp1bench.records.layout import RunDir
from mp1bench.records.lock import is_locked, run_lock


class RunFolder:
    """The run's folders (`dir`) and the files in them that are not scored records."""

    run_id: str
    dir: RunDir

    # -- the folders ------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        """Return the records folder (what a user is pointed at; videos live under it)."""
        return self.dir.path

    @property
    def done(self) -> bool:
        """Return True when the run finished (its summary is written)."""
        return self.dir.done

    @property
    def weights_dir(self) -> Path:
        """Return the weights folder (never committed), where logger files go too."""
        return self.dir.weights

    def exists(self) -> bool:
        """Return True when the records folder exists (the run was started here)."""
        return self.dir.path.exists()

    def has_evaluations(self) -> bool:
        """Return True when the run's evaluations file exists (it may hold none yet)."""
        return self.dir.evals.exists()

    def started(self) -> bool:
        """Return True when the run has recorded an evaluation or a trained epoch."""
        return self.has_evaluations() or self.dir.train_log.exists()

    def remove(self) -> None:
        """Remove the records folder (a run refused on bad input leaves nothing)."""
        shutil.rmtree(self.dir.path, ignore_errors=True)

    def clean_temporaries(self) -> int:
        """Remove the `.*.tmp` files an atomic write killed mid-way left; return how many.
        Call it only as the run's one writer (holding its lock)."""
        return clean_temporaries(self.dir.path, self.dir.weights, self.dir.extra_evals)

    # -- the lock ---------------------------------------------------------------------------
    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the run's lock for the block (RunBusy when another live process holds it)."""
        with run_lock(self.dir.weights):
            yield

    def running(self) -> bool:
        """Return True when a live process holds the run's lock."""
        return is_locked(self.dir.weights)

    # -- failures and hosts -----------------------------------------------------------------
    def _error_file(self, variant: str | None) -> Path:
        return self.dir.variant_error(variant) if variant else self.dir.error

    @property
    def error_path(self) -> Path:
        """Return the training's failure record's path (to point a user at its traceback)."""
        return self.dir.error

    def error(self, variant: str | None = None) -> str | None:
        """Return the recorded failure of the run's training (or of inference-only variant
        `variant`'s evaluation), or None."""
        path = self._error_file(variant)
        return str(read_json(path).get("error", "")) if path.exists() else None

    def write_error(self, record: dict[str, Any], variant: str | None = None) -> None:
        """Record why the training (or variant `variant`'s evaluation) failed."""
        write_json(self._error_file(variant), {"run_id": self.run_id, **record})

    def clear_error(self) -> None:
        """Forget the training's failure record (the run is tried again)."""
        self.dir.error.unlink(missing_ok=True)

    def note_host(self, info: dict[str, Any]) -> None:
        """Append where and when an attempt of the run started (where.jsonl)."""
        append_jsonl(self.dir.where, info)

    # -- checkpoint and final weights -------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        """Return the checkpoint's path (to name it in a message)."""
        return self.dir.ckpt

    def has_checkpoint(self) -> bool:
        return self.dir.ckpt.exists()

    def save_checkpoint(self, state: dict[str, Any]) -> None:
        """Write the checkpoint atomically, stamped with the run's id."""
        self.dir.save_checkpoint({**state, "run_id": self.run_id})

    def load_checkpoint(self) -> dict[str, Any] | None:
        """Return the checkpoint, or None when there is none (UserError when unreadable)."""
        return self.dir.load_checkpoint()

    def drop_checkpoint(self) -> None:
        self.dir.ckpt.unlink(missing_ok=True)

    @property
    def weights_path(self) -> Path:
        """Return the final weights' path (to name it in a message)."""
        return self.dir.final

    def has_weights(self) -> bool:
        return self.dir.final.exists()

    def save_weights(self, data: dict[str, Any]) -> None:
        """Write the final weights (`records.weights.pack`'s dict) atomically."""
        self.dir.save_final(data)

    def load_weights(self) -> dict[str, Any]:
        """Return the final weights, checked to be this run's (UserError otherwise)."""
        return self.dir.load_weights()


def clean_temporaries(*folders: Path) -> int:
    """Remove the `.*.tmp` files that an atomic write killed mid-way (SIGKILL) left in
    `folders`; return how many. Call it only as the run's one writer (holding its lock)."""
    n = 0
    for folder in folders:
        for tmp in folder.glob(".*.tmp") if folder.is_dir() else ():
            if tmp.is_file():
                tmp.unlink(missing_ok=True)
                n += 1
    return n
