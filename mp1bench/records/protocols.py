"""The paper's aggregation protocol as pure functions: per-run scores, then seeds, then tasks.

Per run the paper takes the mean of the 5 highest evaluation success rates (`paper_top5`); per
task the mean and std of that over seeds (`aggregate_seeds`); a table column is the mean over
its tasks with the mean of the per-task stds as its ± (`aggregate_tasks`).

The paper does not say which standard deviation it reports. Here the default is the population
std (ddof=0, numpy's default, what a `np.std` call in an analysis script gives); with 3 seeds
the sample std (ddof=1) is sqrt(3/2) = 1.22 times larger. Pass ddof=1 to get it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DEFAULT_DDOF = 0


def _rates(rates: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.asarray(rates, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError("a run with no evaluations has no score")
    return arr


def paper_top5(rates: Sequence[float] | np.ndarray, k: int = 5) -> float:
    """Return the mean of the `k` highest evaluation success rates of a run (of all when it has
    fewer than k); raise ValueError for an empty list."""
    arr = np.sort(_rates(rates))[::-1]
    return float(arr[:k].mean())


def final(rates: Sequence[float] | np.ndarray) -> float:
    """Return the success rate of the last evaluation; raise ValueError for an empty list."""
    return float(_rates(rates)[-1])


def best(rates: Sequence[float] | np.ndarray) -> float:
    """Return the highest evaluation success rate; raise ValueError for an empty list."""
    return float(_rates(rates).max())


def aggregate_seeds(
    values: Sequence[float] | np.ndarray, ddof: int = DEFAULT_DDOF
) -> tuple[float, float]:
    """Return (mean, std) over seeds, NaNs (missing seeds) left out; std uses `ddof` (0 =
    population, the default; see the module docstring). (nan, nan) when no value is left; the
    std of a single seed is 0 with ddof=0 and nan with ddof=1."""
    arr = np.asarray(values, dtype=float).ravel()
    arr = arr[~np.isnan(arr)]
    if arr.size == 0:
        return float("nan"), float("nan")
    std = float(arr.std(ddof=ddof)) if arr.size > ddof else float("nan")
    return float(arr.mean()), std


def aggregate_tasks(
    means: Sequence[float] | np.ndarray, stds: Sequence[float] | np.ndarray
) -> tuple[float, float]:
    """Return a table column over tasks as the paper computes it: (mean of the task means, mean
    of the task stds); NaNs are left out, (nan, nan) when nothing is left."""
    m = np.asarray(means, dtype=float).ravel()
    s = np.asarray(stds, dtype=float).ravel()
    m, s = m[~np.isnan(m)], s[~np.isnan(s)]
    return (
        float(m.mean()) if m.size else float("nan"),
        float(s.mean()) if s.size else float("nan"),
    )
