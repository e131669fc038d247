"""A paired comparison of two sets of runs (X against Y on the tasks both have): per-task
differences, their mean with a Student-t interval over tasks, P(X > Y), and the verdict on
the paper's claim of it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.stats as sps

from mp1bench.report import aggregate as agg
from mp1bench.report import stats
from mp1bench.report import tables as tb

MIN_TASKS = 3  # fewer tasks: no interval, and no verdict


@dataclass(frozen=True)
class Comparison:
    """Runs of X against runs of Y on the tasks both have: per-task differences of seed means
    (points), their mean with a Student-t 95% interval over tasks, on how many tasks X is
    higher, and P(X > Y) with its bootstrap interval. `shape` is the declared comparison's
    (pair, ends, trend, methods), `group` and `variants` (X's, Y's) where it compares two
    variants of a group, `readings` what X − Y below and above 0 would mean."""

    shape: str
    name: str
    claim: str  # what the paper says of it ("" when it says nothing)
    sign: int  # +1: the paper says X > Y, -1: X < Y, 0: no claim
    paper_diff: float | None = None  # the paper's own mean difference, where it prints one
    tasks: tuple[str, ...] = ()
    diffs: tuple[float, ...] = ()
    mean: float = math.nan
    lo: float = math.nan
    hi: float = math.nan
    poi: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    seeds: int = 0
    levels: tuple[float, float] = (math.nan, math.nan)  # mean success of X and of Y, %
    group: str = ""
    variants: tuple[str, str] = ("", "")
    readings: tuple[str, ...] = ()

    @property
    def interval(self) -> bool:
        return not math.isnan(self.lo)

    @property
    def higher(self) -> str:
        """Return "k / m": on how many tasks X is higher than Y, and on how many lower."""
        return f"{sum(d > 0 for d in self.diffs)} / {sum(d < 0 for d in self.diffs)}"

    def verdict(self) -> str:
        """Return what the runs say of the paper's claim: the interval against 0 (its
        direction, or the reading it supports), and whether the paper's own difference lies
        inside it."""
        n = len(self.tasks)
        if not n:
            return "no runs yet"
        if not self.interval:
            return f"cannot settle ({n} task{'s' * (n != 1)}: too few for an interval)"
        if not any(self.diffs):  # a zero-width interval at 0 says nothing of the spread
            level = self.levels[0] if self.levels[0] == self.levels[1] else math.nan
            where = f", both at {level:.0f}%" if level in (0, 100) else ""
            return f"cannot settle (equal on every task{where})"
        paper = ""
        if self.paper_diff is not None:
            inside = self.lo <= self.paper_diff <= self.hi
            paper = f"; the paper's {self.paper_diff:+.1f} is {'in' if inside else 'out'}side"
        if self.lo <= 0 <= self.hi:
            return "cannot settle (the interval includes 0)" + paper
        side = 1 if self.lo > 0 else -1
        if self.readings:
            return self.readings[side > 0]
        if not self.sign:
            return f"X − Y {'>' if side > 0 else '<'} 0 (the paper makes no claim)"
        return ("supports its direction" if side == self.sign else "contradicts it") + paper


def compare(x: pd.DataFrame, y: pd.DataFrame, shape: str, name: str, **known) -> Comparison:
    """Return the Comparison of the done runs `x` against `y` (run cells of collect); `known`
    are its fields that do not come from the runs (claim, sign, paper_diff, group, ...)."""
    known = {"claim": "", "sign": 0} | known
    x, y = x[x.state == "done"], y[y.state == "done"]
    common = sorted(set(x.task) & set(y.task))
    if not common:
        return Comparison(shape, name, **known)
    mx = agg.score_matrix(x[x.task.isin(common)])  # rows: the common tasks, sorted alike
    my = agg.score_matrix(y[y.task.isin(common)])
    rows_x = [r[~np.isnan(r)] for r in mx]
    rows_y = [r[~np.isnan(r)] for r in my]
    diffs = 100 * np.array([a.mean() - b.mean() for a, b in zip(rows_x, rows_y)])
    seeds = min(min(len(r) for r in rows_x), min(len(r) for r in rows_y))
    n, mean, lo, hi = len(common), float(diffs.mean()), math.nan, math.nan
    if n >= MIN_TASKS:  # t over tasks: a bootstrap of 5-10 tasks is too narrow
        half = sps.t.ppf(0.975, n - 1) * diffs.std(ddof=1) / math.sqrt(n)
        lo, hi = mean - half, mean + half
    poi = (stats.poi_point(rows_x, rows_y), math.nan, math.nan)
    if seeds >= 2:
        poi = stats.probability_of_improvement(mx, my)
    elif n >= agg.MIN_TASKS_TO_RESAMPLE:
        poi = stats.task_bootstrap_poi(mx, my)
    levels = (100 * float(np.mean([r.mean() for r in rows_x])),
              100 * float(np.mean([r.mean() for r in rows_y])))  # fmt: skip
    return Comparison(
        shape, name, **known, tasks=tuple(common), diffs=tuple(diffs), mean=mean, lo=lo, hi=hi,
        poi=poi, seeds=seeds, levels=levels,
    )  # fmt: skip


def pm(c: Comparison) -> str:
    """Return the mean difference with its interval ("+4.2 [+1.0, +7.4]"), as printed."""
    if not c.tasks:
        return tb.MISSING
    return f"{c.mean:+.1f} [{c.lo:+.1f}, {c.hi:+.1f}]" if c.interval else f"{c.mean:+.1f}"


def poi_text(c: Comparison) -> str:
    """Return P(X > Y) with its interval where it has one, as printed."""
    if not c.tasks:
        return "—"
    p, lo, hi = c.poi
    return f"{p:.2f} [{lo:.2f}, {hi:.2f}]" if not math.isnan(lo) else f"{p:.2f}"
