"""Robust statistics over task x seed score matrices (rliable's definitions, on numpy/scipy).

A score matrix has one row per task and one column per seed; NaN marks a missing run and is
left out of its task (rows may hold different numbers of seeds).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats as sps

Scores = np.ndarray | Sequence[Sequence[float]]


def _rows(scores: Scores) -> list[np.ndarray]:
    """Return each task's non-NaN scores; raise ValueError if a task or the matrix is empty."""
    rows = [np.asarray(r, dtype=float).ravel() for r in scores]
    rows = [r[~np.isnan(r)] for r in rows]
    if not rows or any(r.size == 0 for r in rows):
        raise ValueError("every task needs at least one score")
    return rows


def iqm(scores: Scores, axis: int | None = None) -> float | np.ndarray:
    """Return the interquartile mean (25% trimmed mean) of all scores (flattened), or along
    `axis` of a dense array."""
    if axis is not None:
        return sps.trim_mean(np.asarray(scores, dtype=float), 0.25, axis=axis)
    return float(sps.trim_mean(np.concatenate(_rows(scores)), 0.25))


def mean_score(scores: Scores, axis: int | None = None) -> float | np.ndarray:
    """Return the mean of all scores (flattened), or along `axis` of a dense array."""
    if axis is not None:
        return np.asarray(scores, dtype=float).mean(axis=axis)
    return float(np.concatenate(_rows(scores)).mean())


def _resample(rows: list[np.ndarray], reps: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Return per task a (reps, n_task) array of its scores drawn with replacement."""
    return [r[rng.integers(0, r.size, size=(reps, r.size))] for r in rows]


def _percentile(point: float, boot: np.ndarray, confidence: float) -> tuple[float, float, float]:
    """Return (point, low, high): the percentile interval of the bootstrap draws `boot`."""
    a = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return point, float(lo), float(hi)


def stratified_bootstrap_ci(
    scores: Scores,
    statistic: Callable[..., np.ndarray] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Return (point estimate, low, high): the percentile interval of `statistic` over `reps`
    resamplings of the seeds within each task (a fixed RNG `seed`). `statistic(x, axis=1)` must
    reduce a (reps, n) array of pooled scores; raise ValueError for an empty task."""
    rows = _rows(scores)
    point = float(statistic(np.concatenate(rows)[None, :], axis=1)[0])
    pooled = np.concatenate(_resample(rows, reps, np.random.default_rng(seed)), axis=1)
    boot = np.asarray(statistic(pooled, axis=1), dtype=float)
    return _percentile(point, boot, confidence)


def task_bootstrap_ci(
    scores: Scores,
    statistic: Callable[..., np.ndarray] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Return (point, low, high): the percentile interval of `statistic` over `reps` draws of
    the tasks with replacement (each task's scores kept whole). With one seed per task the
    stratified bootstrap has nothing to resample; this interval is the uncertainty from which
    tasks were run, not from seed-to-seed noise (the paper's tasks are a fixed set, so it
    overstates nothing about seeds and says nothing about them)."""
    rows = _rows(scores)
    point = float(statistic(np.concatenate(rows)[None, :], axis=1)[0])
    rng = np.random.default_rng(seed)
    boot = np.empty(reps)
    for i in range(reps):
        pick = rng.integers(0, len(rows), size=len(rows))
        boot[i] = float(statistic(np.concatenate([rows[j] for j in pick])[None, :], axis=1)[0])
    return _percentile(point, boot, confidence)


def task_bootstrap_poi(
    x: Scores, y: Scores, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Return (P(X > Y), low, high) with the interval from resampling tasks (see
    `task_bootstrap_ci`); rows of x and y are the same tasks."""
    xr, yr = _rows(x), _rows(y)
    if len(xr) != len(yr):
        raise ValueError(f"x has {len(xr)} tasks and y has {len(yr)}")
    per_task = np.array([pairwise_poi(a, b) for a, b in zip(xr, yr)])
    rng = np.random.default_rng(seed)
    boot = per_task[rng.integers(0, len(per_task), size=(reps, len(per_task)))].mean(axis=1)
    return _percentile(float(per_task.mean()), boot, confidence)


def pairwise_poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Return P(X > Y) + P(X = Y)/2 over the last axis pairs of x (..., n) and y (..., m)."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-2, -1))


def poi_point(x_rows: Sequence[np.ndarray], y_rows: Sequence[np.ndarray]) -> float:
    """Return P(X > Y): the mean over tasks of `pairwise_poi` of each task's runs of X and Y
    (rows of one task each, any number of runs per row)."""
    return float(np.mean([pairwise_poi(a, b) for a, b in zip(x_rows, y_rows, strict=True)]))


def probability_of_improvement(
    x: Scores, y: Scores, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Return (P(X > Y), low, high): the mean over tasks of the Mann-Whitney probability that a
    run of X beats a run of Y on that task (ties count one half), and its stratified bootstrap
    percentile interval (seeds of X and of Y resampled within each task). Rows of x and y are
    the same tasks; raise ValueError when their task counts differ or a task is empty."""
    xr, yr = _rows(x), _rows(y)
    if len(xr) != len(yr):
        raise ValueError(f"x has {len(xr)} tasks and y has {len(yr)}")
    point = poi_point(xr, yr)
    rng = np.random.default_rng(seed)
    bx, by = _resample(xr, reps, rng), _resample(yr, reps, rng)
    boot = np.mean([pairwise_poi(a, b) for a, b in zip(bx, by)], axis=0)
    return _percentile(point, boot, confidence)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Return the Wilson score interval of a success probability after `k` successes in `n`
    episodes; (nan, nan) for n = 0; raise ValueError unless 0 <= k <= n."""
    if n == 0:
        return float("nan"), float("nan")
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    z = float(sps.norm.ppf(1.0 - (1.0 - confidence) / 2.0))
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))
