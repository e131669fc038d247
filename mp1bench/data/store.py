"""The zarr demo store in DP3's layout (zarr format 2), written atomically and read defensively."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mp1bench.errors import UserError

# our key -> the array under data/ in DP3's layout
DISK_NAMES = {"point_cloud": "point_cloud", "agent_pos": "state", "action": "action"}
STORE_FORMAT = 1  # bump when the layout or the attributes change meaning
STALE_TMP_S = (60.0, 3600.0)
"""A store's temporary is a killed write's once unwritten this long (seconds) while no writer
holds the store's lock (a write into one takes seconds), or this long whatever the lock."""


@dataclass
class EpisodeStore:
    """Episodes concatenated over time: arrays[key][episode_ends[i-1]:episode_ends[i]].

    arrays holds "point_cloud" (T, N, 3), "agent_pos" (T, Ds) and "action" (T, Da), float32.
    """

    path: Path
    arrays: dict[str, np.ndarray]
    episode_ends: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def n_episodes(self) -> int:
        """Return the number of episodes."""
        return len(self.episode_ends)

    @property
    def n_steps(self) -> int:
        """Return the total number of time steps over all episodes."""
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0

    def digest(self) -> str:
        """Return the sha256 (16 hex digits) of the episodes' content: every array's dtype,
        shape and bytes and the episode ends; attributes (versions, times) are left out, so
        the same seed regenerated on another machine gives the same digest."""
        h = hashlib.sha256()
        for key in sorted(self.arrays):
            arr = np.ascontiguousarray(self.arrays[key])
            h.update(f"{key}:{arr.dtype.str}:{arr.shape}".encode())
            h.update(arr.tobytes())
        h.update(np.ascontiguousarray(self.episode_ends, dtype=np.int64).tobytes())
        return h.hexdigest()[:16]

    def episode_bounds(self, i: int) -> tuple[int, int]:
        """Return (start, end) time indices of episode `i`."""
        start = int(self.episode_ends[i - 1]) if i > 0 else 0
        return start, int(self.episode_ends[i])

    def episode(self, i: int) -> dict[str, np.ndarray]:
        """Return the arrays of episode `i` (views, not copies)."""
        start, end = self.episode_bounds(i)
        return {k: v[start:end] for k, v in self.arrays.items()}


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_store(
    path: str | Path, episodes: Sequence[Mapping[str, np.ndarray]], attrs: Mapping[str, Any]
) -> Path:
    """Write `episodes` (each {"point_cloud", "agent_pos", "action"} over its T_i steps) and
    `attrs` (JSON-serialisable; stored as attributes of the `meta` group) to a new store.

    The store is built in a temporary folder next to `path` and renamed into place when
    complete. Returns the path. Raises UserError if `path` exists (nothing is ever
    overwritten), if there are no episodes, or if shapes disagree between episodes.
    """
    import zarr

    path = Path(path)
    if path.exists():
        raise UserError(f"demo store {path} already exists; not overwriting it")
    if not episodes:
        raise UserError(f"demo store {path}: no episodes to write")
    joined: dict[str, np.ndarray] = {}
    for key in DISK_NAMES:
        parts = [np.asarray(ep[key], dtype=np.float32) for ep in episodes]
        lengths = [len(p) for p in parts]
        if any(p.shape[1:] != parts[0].shape[1:] for p in parts):
            raise UserError(f"demo store {path}: episodes disagree on the shape of {key}")
        joined[key] = np.concatenate(parts, axis=0)
    lengths = [len(np.asarray(ep["action"])) for ep in episodes]
    for ep in episodes:
        if len({len(np.asarray(ep[k])) for k in DISK_NAMES}) != 1:
            raise UserError(f"demo store {path}: an episode's arrays differ in length")
    if min(lengths) < 1:
        raise UserError(f"demo store {path}: an episode has no steps")
    episode_ends = np.cumsum(lengths).astype(np.int64)

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        root = zarr.open_group(str(tmp), mode="w", zarr_format=2)
        data = root.create_group("data")
        meta = root.create_group("meta")
        config = {"write_empty_chunks": True}  # every chunk on disk: truncation is detectable
        for key, disk in DISK_NAMES.items():
            arr = joined[key]
            chunks = (min(len(arr), 100),) + arr.shape[1:]
            data.create_array(disk, data=arr, chunks=chunks, config=config)
        meta.create_array("episode_ends", data=episode_ends, config=config)
        meta.attrs.update(_jsonable({"store_format": STORE_FORMAT, **dict(attrs)}))
        os.rename(tmp, path)  # fails (never replaces) if a non-empty folder appeared there
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if path.exists():
            raise UserError(
                f"demo store {path} appeared while writing; not overwriting it"
            ) from exc
        raise UserError(f"demo store {path}: cannot write ({exc})") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def remove_stale_temporaries(folder: Path) -> int:
    """Remove from `folder` the temporaries of store writes killed mid-way (write_store's
    `.<store>.<random>.tmp/`; see STALE_TMP_S); return how many. Nothing is raised: a
    read-only folder keeps them."""
    removed = 0
    for tmp in folder.glob(".*.zarr.*.tmp") if folder.is_dir() else ():
        try:
            newest = max(p.stat().st_mtime for p in [tmp, *tmp.rglob("*")])
        except OSError:  # renamed into place or removed meanwhile
            continue
        store = tmp.name[1:].removesuffix(".tmp").rsplit(".", 1)[0]
        age, (unlocked_s, any_s) = time.time() - newest, STALE_TMP_S
        if tmp.is_dir() and (age > any_s or (age > unlocked_s and not _held(folder, store))):
            shutil.rmtree(tmp, ignore_errors=True)
            removed += not tmp.exists()
    return removed


def _held(folder: Path, store: str) -> bool:
    """Return True while a process holds the lock of store `store` in `folder` (the demos'
    writers hold <store>.lock for the whole generation and write)."""
    try:
        fd = os.open(folder / f"{store}.lock", os.O_RDONLY)
    except OSError:  # no lock file: no writer ever locked it
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # refused while a writer holds it
    except OSError:
        return True
    else:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def _refuse_object_dtype(path: Path, name: str) -> None:
    """Raise UserError when a v2 array's metadata declares an object dtype or a pickle codec."""
    meta_file = path / name / ".zarray"
    if not meta_file.is_file():
        return
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"demo store {path}: {name}/.zarray is unreadable ({exc})") from exc
    codecs = [c for c in (meta.get("filters") or []) + [meta.get("compressor") or {}] if c]
    if "O" in str(meta.get("dtype")) or any(c.get("id") == "pickle" for c in codecs):
        raise UserError(
            f"demo store {path}: {name} has object dtype (a pickle codec would run code on read); "
            "refusing to read it"
        )


def _read_array(path: Path, root: Any, name: str) -> np.ndarray:
    _refuse_object_dtype(path, name)
    if name not in root:
        raise UserError(f"demo store {path} is incomplete: missing array {name}")
    arr = root[name]
    if not hasattr(arr, "dtype"):
        raise UserError(f"demo store {path}: {name} is a group, expected an array")
    if arr.dtype.kind not in "fiub":
        raise UserError(f"demo store {path}: {name} has non-numeric dtype {arr.dtype}; refusing")
    if arr.nchunks_initialized < arr.nchunks:
        missing = arr.nchunks - arr.nchunks_initialized
        raise UserError(
            f"demo store {path} is truncated: {name} lacks {missing} of {arr.nchunks} chunks"
        )
    try:
        return np.asarray(arr[...])
    except Exception as exc:  # a corrupt chunk surfaces as a codec error
        raise UserError(f"demo store {path}: {name} is corrupt ({type(exc).__name__})") from exc


def read_store(path: str | Path) -> EpisodeStore:
    """Read a demo store written by `write_store` or by DP3's own scripts.

    DP3's extra arrays (img, depth, full_state) are ignored and colour channels of its
    point clouds dropped. Returns an EpisodeStore of float32 arrays. Raises UserError (one
    line naming the path) for a missing, truncated or corrupt store: a missing array,
    episode_ends not strictly increasing or not ending at the array length, arrays of
    different lengths, or an object dtype (refused: a pickle codec runs code on read).
    """
    import zarr

    path = Path(path)
    if not path.exists():
        raise UserError(f"no demo store at {path}")
    try:
        root = zarr.open_group(str(path), mode="r")
    except Exception as exc:
        raise UserError(f"demo store {path} is not a readable zarr group ({exc})") from exc
    arrays: dict[str, np.ndarray] = {}
    for key, disk in DISK_NAMES.items():
        arr = _read_array(path, root, f"data/{disk}")
        if arr.ndim < 2:
            raise UserError(f"demo store {path}: data/{disk} has shape {arr.shape}")
        arrays[key] = arr.astype(np.float32, copy=False)
    if arrays["point_cloud"].ndim != 3 or arrays["point_cloud"].shape[-1] < 3:
        raise UserError(
            f"demo store {path}: data/point_cloud has shape {arrays['point_cloud'].shape}, "
            "expected (T, N, 3) or (T, N, 6)"
        )
    arrays["point_cloud"] = np.ascontiguousarray(arrays["point_cloud"][..., :3])
    ends = _read_array(path, root, "meta/episode_ends")
    if ends.ndim != 1 or ends.dtype.kind not in "iu" or len(ends) == 0:
        raise UserError(f"demo store {path}: meta/episode_ends must be a non-empty 1-d int array")
    ends = ends.astype(np.int64)
    lengths = {key: len(a) for key, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise UserError(f"demo store {path}: arrays differ in length {lengths}")
    if ends[0] <= 0 or np.any(np.diff(ends) <= 0):
        raise UserError(f"demo store {path}: meta/episode_ends is not strictly increasing")
    if int(ends[-1]) != lengths["action"]:
        raise UserError(
            f"demo store {path}: meta/episode_ends ends at {int(ends[-1])} "
            f"but the arrays hold {lengths['action']} steps"
        )
    attrs = {**dict(root.attrs), **dict(root["meta"].attrs)}
    return EpisodeStore(path=path, arrays=arrays, episode_ends=ends, attrs=attrs)


def check_store(store: EpisodeStore, points: int, agent_pos_dim: int, action_dim: int) -> None:
    """Raise UserError (one line naming the store) unless its clouds hold `points` points, its
    agent_pos and actions have the task's dims and every value is finite."""
    shapes = {
        "point_cloud": store.arrays["point_cloud"].shape[1],
        "agent_pos": store.arrays["agent_pos"].shape[-1],
        "action": store.arrays["action"].shape[-1],
    }
    wanted = {"point_cloud": points, "agent_pos": agent_pos_dim, "action": action_dim}
    said = store.attrs.get("points")
    if said is not None and said != shapes["point_cloud"]:
        raise UserError(
            f"demo store {store.path}: its meta says {said} points per cloud but its clouds "
            f"hold {shapes['point_cloud']}; the store is corrupt"
        )
    for key, size in shapes.items():
        if size != wanted[key]:
            what = "points per cloud" if key == "point_cloud" else f"{key} dims"
            raise UserError(f"demo store {store.path}: {size} {what}, the run needs {wanted[key]}")
    for key, arr in store.arrays.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            step = int(np.argwhere(bad)[0][0])
            raise UserError(
                f"demo store {store.path}: data/{DISK_NAMES[key]} holds {int(bad.sum())} "
                f"NaN or infinite values (first at step {step})"
            )
