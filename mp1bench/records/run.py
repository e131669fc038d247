"""One run's records folder, read and written through one class: its stored spec, its
evaluations, its variants' evaluations, its training log and its summary (and, through its
base `RunFolder`, every other file of the run). Every record names its run; a folder whose
spec is another run's, or a line of another run, is refused."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mp1bench.config import RunSpec, TrainConfig, eval_epochs, to_dict
from mp1bench.errors import UserError
from mp1bench.files import (
    append_jsonl,
    read_json,
    read_jsonl,
    write_atomic,
    write_json,
    write_jsonl,
)
from mp1bench.records.folder import RunFolder
from mp1bench.records.layout import RECORDS, RunDir, results_root
from mp1bench.records.schema import Evaluation, Summary

log = logging.getLogger(__name__)
VARIANT_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_=.+-")


def check_name(kind: str, name: str) -> str:
    """Return `name` if it is safe as a file or folder name (letters, digits, _ = . + -, not
    starting with a dot); raise UserError otherwise (a name never leaves its folder)."""
    if not name or name.startswith(".") or not set(name) <= VARIANT_NAME_CHARS:
        raise UserError(
            f"{kind} name {name!r} must be non-empty letters, digits and _ = . + - (not starting "
            "with a dot): it names a file"
        )
    return name


SCRATCH_IGNORE = "# the records of a throwaway (scratch) profile's run: never committed\n*\n"


@dataclass(frozen=True)
class RunRecords(RunFolder):
    """The records of run `run_id` and every other file of its folders (`RunFolder`)."""

    run_id: str
    dir: RunDir

    @classmethod
    def of(cls, run_id: str, results: str | Path | None = None) -> RunRecords:
        return cls(run_id, RunDir.of(run_id, results))

    # -- the stored spec ------------------------------------------------------------------
    def write_spec(self, spec: RunSpec, scratch: bool = False) -> None:
        """Write spec.json, or check the one there is this spec's (UserError if not); the
        records of a `scratch` run (a throwaway profile's, e.g. smoke) are kept where git
        never sees them."""
        stored = to_dict(spec)
        if self.dir.spec.exists():
            if read_json(self.dir.spec).get("spec") != stored:
                raise UserError(f"{self.dir.spec} holds another spec; the run folder is corrupt")
            return
        write_json(self.dir.spec, {"run_id": spec.run_id, "spec": stored})
        if scratch:
            write_atomic(self.dir.path / ".gitignore", SCRATCH_IGNORE.encode())

    def check_owner(self) -> None:
        """Raise UserError when the folder's spec.json is another run's (a copied folder)."""
        if not self.dir.spec.exists():
            return
        stored = read_json(self.dir.spec)
        spec = stored.get("spec") if isinstance(stored, dict) else None
        if not isinstance(spec, dict):
            raise UserError(f"{self.dir.spec} holds no spec; the run folder is corrupt")
        actual = stored.get("run_id")
        if {"versions", "task_settings"} <= spec.keys():  # a whole spec: its hash says whose
            try:
                actual = RunSpec(**spec).run_id
            except TypeError as exc:
                raise UserError(f"{self.dir.spec} is not a run spec ({exc})") from exc
        if actual != self.run_id or stored.get("run_id", actual) != self.run_id:
            raise UserError(
                f"{self.dir.path} holds run {actual}'s records, not run {self.run_id}'s "
                "(a copied folder?)"
            )

    # -- evaluations ------------------------------------------------------------------------
    def _read_lines(self, path: Path) -> list[Evaluation]:
        """Return the evaluations of a JSON-lines file: a torn last line (a crash mid-write)
        is dropped, a garbled line before it is a corrupt record, and so is a line of another
        run."""
        if not path.exists():
            return []
        lines = path.read_text().splitlines()
        out = []
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError as exc:
                if i == len(lines) - 1:
                    continue  # torn by a crash; the evaluation is redone
                raise UserError(f"{path} line {i + 1} is garbled; the record is corrupt") from exc
            ev = Evaluation.read(rec, f"{path} line {i + 1}")
            if ev.run_id not in (None, self.run_id):
                raise UserError(f"{path} line {i + 1} is run {ev.run_id}'s, not {self.run_id}'s")
            out.append(ev)
        return out

    def evaluations(self) -> list[Evaluation]:
        """Return the in-training evaluations, one per epoch (the first wins), in epoch order."""
        self.check_owner()
        seen: dict[int, Evaluation] = {}
        for ev in self._read_lines(self.dir.evals):
            seen.setdefault(ev.epoch, ev)
        return [seen[e] for e in sorted(seen)]

    def append_evaluation(self, ev: Evaluation) -> None:
        """Append one in-training evaluation (stamped with this run's id and the schema)."""
        append_jsonl(self.dir.evals, {**ev.record(), "run_id": self.run_id})

    def variant(self, name: str) -> Evaluation | None:
        """Return the evaluation of inference-only variant `name`, or None if not recorded."""
        found = self._read_lines(self.dir.variant_file(check_name("variant", name)))
        return found[0] if found else None

    def append_variant(self, name: str, ev: Evaluation) -> None:
        """Record inference-only variant `name`'s evaluation."""
        path = self.dir.variant_file(check_name("variant", name))
        append_jsonl(path, {**ev.record(), "name": name, "run_id": self.run_id})

    def missing(self, cfg: TrainConfig, upto: int | None = None) -> list[int]:
        """Return the epochs (up to `upto`, default all) that `cfg` evaluates and that have no
        record: a finished run with any is incomplete."""
        done = {ev.epoch for ev in self.evaluations()}
        due = eval_epochs(cfg)
        return [e for e in due if e not in done and (upto is None or e <= upto)]

    # -- training log ---------------------------------------------------------------------
    def log_epoch(self, epoch: int, step: int, loss: float) -> None:
        append_jsonl(self.dir.train_log, {"epoch": epoch, "step": step, "loss": loss})

    def cut_log(self, before: int) -> None:
        """Keep the training log's lines of epochs before `before` (epochs trained again
        after a resume are logged again)."""
        if self.dir.train_log.exists():
            kept = [r for r in read_jsonl(self.dir.train_log) if r.get("epoch", -1) < before]
            write_jsonl(self.dir.train_log, kept)

    def last_epoch(self) -> int | None:
        """Return the last epoch the training log holds (None: no epoch logged yet)."""
        if not self.dir.train_log.exists():
            return None
        epochs = [r["epoch"] for r in read_jsonl(self.dir.train_log) if "epoch" in r]
        return max(epochs) if epochs else None

    def forget(self) -> None:
        """Remove the evaluations and training log (a run restarting from epoch 0)."""
        for path in (self.dir.evals, self.dir.train_log):
            path.unlink(missing_ok=True)

    # -- summary ----------------------------------------------------------------------------
    def summary(self) -> Summary | None:
        """Return the finished run's summary, or None if the run has not finished."""
        if not self.dir.summary.exists():
            return None
        self.check_owner()
        return self._read_summary()

    def _read_summary(self) -> Summary:
        summary = Summary.read(read_json(self.dir.summary), str(self.dir.summary))
        if summary.run_id != self.run_id:
            raise UserError(f"{self.dir.summary} is run {summary.run_id}'s, not {self.run_id}'s")
        return summary

    def summary_or_set_aside(self) -> Summary | None:
        """Return the finished run's summary, or None if the run has not finished; a corrupt
        summary.json (not JSON, not a summary, another run's) is renamed to
        summary.json.corrupt-<UTC time>, with a warning, and None returned: the run is no
        longer finished and trains again. Call it only as the run's one writer."""
        if not self.dir.summary.exists():
            return None
        self.check_owner()  # a copied folder is refused, not repaired
        try:
            return self._read_summary()
        except UserError as exc:
            stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S.%fZ")
            aside = self.dir.summary.with_name(f"{self.dir.summary.name}.corrupt-{stamp}")
            os.replace(self.dir.summary, aside)
            log.warning("%s; set aside as %s: run %s trains again", exc, aside.name, self.run_id)
            return None

    def write_summary(self, summary: Summary) -> None:
        write_json(self.dir.summary, summary.record())

    # -- state ------------------------------------------------------------------------------
    def state(self, spec: RunSpec) -> dict[str, Any]:
        """Return the run's state (`records.state.run_state`)."""
        from mp1bench.records.state import run_state

        return run_state(self, spec)


def finished_runs(results: str | Path | None = None) -> Iterator[RunRecords]:
    """Yield the records of every finished run under <results>/records, in run-id order."""
    base = results_root(results) / RECORDS
    for path in sorted(base.glob("*/summary.json")) if base.exists() else []:
        yield RunRecords.of(path.parent.name, results)
