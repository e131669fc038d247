"""Import Minari (D4RL) Adroit datasets as demo stores: replay the recorded simulator states,
render each step's point cloud, keep the recorded action.

A Minari dataset directory holds `data/main_data.hdf5` with one group `episode_<i>` per
episode: `actions` (T, Da), `observations`, `rewards`, `terminations`, `truncations` and
`infos/...`. The D4RL Adroit datasets record the simulator state in `infos/state/`: `qpos`,
`qvel` and the task's placement (door `door_body_pos`, hammer `board_pos`, pen
`desired_orien`), with T + 1 rows (the reset state, then the state after each step) as Minari
records infos; T rows are read as the states before each action. The store is written where
`generate_demos` would write a demo set with the same n, points and seed, so training reuses it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from mp1bench.data.demos import demo_path, store_attrs
from mp1bench.data.store import write_store
from mp1bench.errors import UserError
from mp1bench.registry import find_task

DATA_FILE = Path("data") / "main_data.hdf5"
_EPISODE = re.compile(r"episode_(\d+)$")


def _h5py() -> Any:
    try:
        import h5py
    except ImportError as exc:
        raise UserError(
            "importing Minari datasets needs h5py: pip install 'mp1bench[minari]'"
        ) from exc
    return h5py


def dataset_file(dataset_dir: str | Path) -> Path:
    """Return the HDF5 file of a Minari dataset directory (or the file itself if given)."""
    path = Path(dataset_dir)
    file = path if path.is_file() else path / DATA_FILE
    if not file.is_file():
        raise UserError(f"no Minari dataset at {path}: expected {path / DATA_FILE}")
    return file


def episode_names(h5: Any) -> list[str]:
    """Return the `episode_<i>` group names of an open file, ordered by i."""
    names = [k for k in h5 if _EPISODE.match(k)]
    return sorted(names, key=lambda k: int(_EPISODE.match(k).group(1)))


def read_episode(group: Any, state_keys: list[str]) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Return (actions (T, Da), the T states before each action as env state dicts)."""
    actions = np.asarray(group["actions"], dtype=np.float64)
    if "infos" not in group or "state" not in group["infos"]:
        raise UserError(f"{group.name}: no infos/state (not a D4RL Adroit dataset)")
    state = group["infos"]["state"]
    missing = [k for k in state_keys if k not in state]
    if missing:
        raise UserError(f"{group.name}: infos/state lacks {', '.join(missing)}")
    columns = {k: np.asarray(state[k], dtype=np.float64) for k in state_keys}
    rows = {len(v) for v in columns.values()}
    steps = len(actions)
    if rows not in ({steps}, {steps + 1}):
        raise UserError(
            f"{group.name}: {steps} actions but infos/state has {sorted(rows)} rows "
            f"(expected {steps} or {steps + 1})"
        )
    states = [{k: v[t] for k, v in columns.items()} for t in range(steps)]
    return actions, states


def replay_episode(
    env: Any, actions: np.ndarray, states: list[dict[str, Any]]
) -> dict[str, np.ndarray]:
    """Set each recorded state in `env` and return the episode's {point_cloud, agent_pos,
    action} arrays (the recorded actions, clipped to the action space)."""
    frames: dict[str, list[np.ndarray]] = {"point_cloud": [], "agent_pos": [], "action": []}
    low, high = env.action_space.low, env.action_space.high
    for action, state in zip(actions, states, strict=True):
        env.raw.set_env_state(state)
        obs = env.observe()
        frames["point_cloud"].append(obs["point_cloud"])
        frames["agent_pos"].append(obs["agent_pos"])
        frames["action"].append(np.clip(action, low, high))
    return {k: np.stack(v).astype(np.float32) for k, v in frames.items()}


def _episode_success(group: Any) -> bool | None:
    infos = group.get("infos")
    if infos is None or "success" not in infos:
        return None
    flags = np.asarray(infos["success"]).reshape(-1)
    return bool(flags[-1]) if len(flags) else None


def import_minari(
    task: str,
    dataset_dir: str | Path,
    n: int | None = None,
    points: int = 512,
    seed: int = 0,
    root: str | Path | None = None,
    progress: bool = True,
) -> Path:
    """Write the first `n` episodes (all when None) of a Minari Adroit dataset as the demo
    store of `task` and return its path (see `demo_path`; `seed` only names the store).

    Raises UserError for an unknown task, a task without state import (not Adroit), a missing
    or malformed dataset, a dataset whose actions do not fit the task, or an existing store.
    """
    h5py = _h5py()
    suite, info = find_task(task)
    state_keys = info.extra.get("minari_state_keys")
    if not state_keys:
        raise UserError(f"task {info.name!r} cannot import Minari datasets (Adroit tasks can)")
    if points < 1 or (n is not None and n < 1):
        raise UserError(f"need n >= 1 and points >= 1, got n={n}, points={points}")
    file = dataset_file(dataset_dir)
    with h5py.File(file, "r") as h5:
        names = episode_names(h5)
        if not names:
            raise UserError(f"{file} holds no episode_<i> groups")
        if n is not None and n > len(names):
            raise UserError(f"{file} holds {len(names)} episodes, fewer than n={n}")
        names = names[: n or len(names)]
        path = demo_path(suite.name, info.name, len(names), points, seed, root)
        if path.exists():
            raise UserError(f"demo store {path} already exists; not overwriting it")
        env = suite.make_env(info.name, seed, points)
        episodes, success = [], []
        try:
            env.reset(seed=seed)
            for name in tqdm(names, desc=f"import {info.name}", unit="ep", disable=not progress):
                shape = h5[name]["actions"].shape if "actions" in h5[name] else None
                if shape is None or len(shape) != 2 or shape[1] != info.action_dim:
                    raise UserError(
                        f"{file}:{name}: actions of shape {shape}, but {info.name} "
                        f"takes {info.action_dim}-d actions"
                    )
                actions, states = read_episode(h5[name], list(state_keys))
                episodes.append(replay_episode(env, actions, states))
                success.append(_episode_success(h5[name]))
        finally:
            env.close()
        dataset_id = str(h5.attrs.get("dataset_id", Path(dataset_dir).name))
    attrs = {
        **store_attrs("mp1bench.data.minari_import", suite, info, points, seed),
        "source": {"format": "minari", "dataset_id": dataset_id, "path": str(file)},
        "source_episodes": names,
        "success": success,
    }
    return write_store(path, episodes, attrs)
