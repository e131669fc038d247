"""Build an experiment's report into its folder: the builder its `report` key names
(`BUILDERS`) returns the report's sections, `sections.write_report` writes them; the report is
built aside and moved into place whole (one writer at a time)."""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from mp1bench.errors import UserError
from mp1bench.files import _umask
from mp1bench.grid import load_experiment
from mp1bench.records.layout import no_records_note
from mp1bench.records.layout import results_root as _root
from mp1bench.records.lock import waiting_lock
from mp1bench.report.job import ReportJob
from mp1bench.report.sections import Section, write_report

log = logging.getLogger(__name__)

Builder = Callable[[ReportJob], Sequence[Section]]
BUILDERS: dict[str, str] = {  # an experiment's `report` key -> its builder ("module:function")
    "standard": "mp1bench.report.standard:standard_sections",
    "scaling": "mp1bench.report.scaling:scaling_sections",
    "ablations": "mp1bench.report.ablations:ablations_sections",
}


def builder_of(kind: str) -> Builder:
    """Return the builder of report `kind` (a key of BUILDERS), imported only when asked for;
    raise UserError naming the known ones for any other."""
    if kind not in BUILDERS:
        raise UserError(f"no report named {kind!r}: the reports are {', '.join(BUILDERS)}")
    module, name = BUILDERS[kind].split(":")
    return getattr(importlib.import_module(module), name)


def build_report(
    experiment: str,
    results_root: str | Path | None = None,
    out: str | Path | None = None,
    profile: str | None = None,
    seeds: list[int] | None = None,
) -> Path:
    """Write the tables (<out>/tables/*.{md,tex,csv}), figures (<out>/figures/*.png) and
    <out>/REPORT.md of `experiment` (default out: <results>/reports/<name>) and return the path
    of REPORT.md. Raises UserError for an unknown experiment or a corrupt run file."""
    root = _root(results_root)
    exp = load_experiment(experiment)
    if note := no_records_note(root):
        raise UserError(note)
    out_dir = Path(out) if out is not None else root / "reports" / exp["name"]
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_scratch(out_dir)
    # a scratch folder of this build's own: builds at once into one folder never share one
    aside = Path(
        tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.", suffix=".building")
    )
    try:
        aside.chmod(0o777 & ~_umask())  # mkdtemp's 0700 would outlive the swap
        job = ReportJob(exp, experiment, root, aside, profile, seeds)
        write_report(aside, builder_of(exp.get("report", "standard"))(job))
        _move_into_place(aside, out_dir)
    finally:
        shutil.rmtree(aside, ignore_errors=True)
    report = out_dir / "REPORT.md"
    log.info("wrote %s", report)
    return report


STALE_SCRATCH_S = 3600.0
"""A scratch folder of a build that wrote nothing for this long is a killed build's."""


def _remove_stale_scratch(out_dir: Path) -> None:
    """Remove the scratch folders of `out_dir`'s killed builds (none written for an hour)."""
    for folder in out_dir.parent.glob(f".{out_dir.name}.*"):
        if folder.is_dir() and folder.name.endswith((".building", ".old")):
            try:
                newest = max(p.stat().st_mtime for p in [folder, *folder.rglob("*")])
            except OSError:  # removed meanwhile
                continue
            if time.time() - newest > STALE_SCRATCH_S:
                shutil.rmtree(folder, ignore_errors=True)


def keep_same_pictures(new: Path, current: Path) -> int:
    """Give each PNG of the new build whose pixels equal the current report's the current
    file's bytes (a rebuild from the same records then leaves git's tree clean, even where the
    PNG encoder's output wobbles); return how many were kept."""
    import numpy as np
    from PIL import Image

    kept = 0
    for png in new.rglob("*.png"):
        before = current / png.relative_to(new)
        if not before.is_file():
            continue
        try:
            with Image.open(png) as a, Image.open(before) as b:
                same = a.size == b.size and np.array_equal(np.asarray(a), np.asarray(b))
        except OSError:
            continue
        if same:
            shutil.copyfile(before, png)
            kept += 1
    return kept


def _move_into_place(aside: Path, out_dir: Path) -> None:
    """Replace `out_dir` by the report built in `aside`, one writer at a time (a lock beside
    `out_dir`: a second writer waits): one atomic exchange of the two folders where the kernel
    has it, else two renames; a report killed while it is built leaves the previous one
    whole, never a mix of two builds. `aside` holds the previous report afterwards."""
    with waiting_lock(out_dir.parent / f".{out_dir.name}.lock"):
        keep_same_pictures(aside, out_dir)
        if out_dir.exists() and _exchange(aside, out_dir):
            return
        old = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.", suffix=".old"))
        try:
            if out_dir.exists():
                os.replace(out_dir, old)  # onto an empty folder: allowed
            aside.rename(out_dir)
        finally:
            shutil.rmtree(old, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap folders `a` and `b` in one step (Linux renameat2 RENAME_EXCHANGE); return False
    where the C library or the file system has no such call."""
    name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(name, use_errno=True) if name else None
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    done = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return done == 0
