"""The env seeds of demos and evaluation episodes, and where demo stores live.

Seed scheme. A demo set with base seed `seed` tries env seeds
`demo_seed(seed, a) = 2 * (seed * ATTEMPTS_PER_SEED + a)` for attempts a = 0, 1, 2, ... (at
most 3n + 10 attempts); evaluation episode e of a run with seed s uses
`eval_seed(s, e) = 2 * (s * ATTEMPTS_PER_SEED + e) + 1`. Demo seeds are even and evaluation
seeds odd, so they never collide, whatever the two base seeds are; different base seeds give
disjoint demo ranges. The seeds of kept episodes are stored in the store's attributes.
"""

from __future__ import annotations

from pathlib import Path

from mp1bench.errors import UserError

ATTEMPTS_PER_SEED = 100_000


def demo_seed(seed: int, attempt: int) -> int:
    """Return the env seed of demo attempt `attempt` of base seed `seed` (always even)."""
    if not 0 <= attempt < ATTEMPTS_PER_SEED or seed < 0:
        raise UserError(f"demo seed needs seed >= 0 and 0 <= attempt < {ATTEMPTS_PER_SEED}")
    return 2 * (seed * ATTEMPTS_PER_SEED + attempt)


def eval_seed(seed: int, episode: int) -> int:
    """Return the env seed of evaluation episode `episode` of run seed `seed` (always odd, so
    never a demo seed)."""
    if not 0 <= episode < ATTEMPTS_PER_SEED or seed < 0:
        raise UserError(f"eval seed needs seed >= 0 and 0 <= episode < {ATTEMPTS_PER_SEED}")
    return 2 * (seed * ATTEMPTS_PER_SEED + episode) + 1


def data_root(root: str | Path | None = None) -> Path:
    """Return the demo root: `root`, else $MP1BENCH_DATA, else the project's data/."""
    from mp1bench.project import default_root

    return default_root("data", "MP1BENCH_DATA", root)


def demo_path(
    suite: str, task: str, n: int, points: int, seed: int, root: str | Path | None = None
) -> Path:
    """Return <root>/<suite>/<task>/n{n}_p{points}_s{seed}.zarr."""
    return data_root(root) / suite / task / f"n{n}_p{points}_s{seed}.zarr"
