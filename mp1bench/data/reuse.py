"""A demo set made from a store of the same task, points and seed but another number of
episodes: the first k kept episodes of an m-demo set are the k-demo set, so a larger store
gives the whole set and a smaller one its start."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mp1bench.data.seeds import demo_seed
from mp1bench.data.store import read_store
from mp1bench.errors import UserError

log = logging.getLogger("mp1bench.data.demos")  # said as the demos' own

Episodes = tuple[list[dict[str, np.ndarray]], list[int], list[int], list[int]]


def sibling_episodes(
    path: Path, n: int, seed: int, stale: Callable[[Path, int, Any], str | None]
) -> Episodes | None:
    """Return the attempts of the n-demo set that a store of the same task, points and seed
    but another count already holds (kept episodes, their seeds, success steps, seeds tried),
    or None when there is no such store of this generator's (`stale(path, m, store)` says
    why an m-episode store is not today's, or None; it raises UserError for a corrupt one).

    A demo episode depends only on its env seed (each attempt starts from
    `env.reset(seed=...)`, the planner seeded from it), and attempts run in a fixed order, so
    the first k kept episodes of an m-demo set are the k-demo set for any k <= m: a larger
    store gives the whole set (when its n-th keep came within the 3n + 10 attempts the n-demo
    set may make), a smaller one its start, and generation goes on from the next attempt.
    The store written is then the one generating from scratch writes (same digest)."""
    best: tuple[int, Path] | None = None
    for other in path.parent.glob(f"n*_{path.name.split('_', 1)[1]}"):
        head = other.name.split("_", 1)[0][1:]
        if other == path or not head.isdigit() or int(head) == n:
            continue
        m = int(head)
        better = best is None or (m > n and (best[0] < n or m < best[0])) or (best[0] < m < n)
        best = (m, other) if better else best
    if best is None:
        return None
    m, other = best
    try:
        store = read_store(other)
        if stale(other, m, store) is not None:  # not today's
            return None
        attrs = store.attrs
        kept, steps, tried = attrs["seeds"], attrs["success_steps"], attrs["attempted_seeds"]
    except (UserError, OSError, KeyError, ValueError):  # unreadable or not ours: generate
        return None
    if attrs.get("generator") != "mp1bench.data.demos" or attrs.get("base_seed") != seed:
        return None
    if tried != [demo_seed(seed, a) for a in range(len(tried))] or len(kept) != m:
        return None
    k = min(n, m)
    through = tried.index(kept[k - 1]) + 1  # attempts up to the k-th keep
    if k == n and through > 3 * n + 10:  # generating n would have given up first
        return None
    episodes = [{key: np.array(v) for key, v in store.episode(i).items()} for i in range(k)]
    log.info("demos %s: the first %d episodes from %s", path.name, k, other.name)
    return episodes, list(kept[:k]), list(steps[:k]), list(tried[: through if k == n else None])
