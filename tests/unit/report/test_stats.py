"""Robust statistics on hand-made score matrices (the per-run protocols are
tests/unit/records/test_protocols.py)."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from mp1bench.report import stats


def test_iqm_and_bootstrap():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)
    assert stats.iqm([[1, 2, 3, 4], [5, 6, 7, 8]]) == pytest.approx(4.5)
    scores = np.array([[0.1, 0.2, 0.3], [0.5, 0.6, np.nan], [0.9, 1.0, 0.8]])
    point, lo, hi = stats.stratified_bootstrap_ci(scores, reps=500, seed=0)
    assert lo <= point <= hi
    assert stats.stratified_bootstrap_ci(scores, reps=500, seed=0) == (point, lo, hi)
    const = stats.stratified_bootstrap_ci(np.full((2, 3), 0.4), stats.mean_score, reps=50)
    assert const == pytest.approx((0.4, 0.4, 0.4))


def test_probability_of_improvement():
    x = np.array([[0.2, 0.4, 0.6], [0.1, 0.5, 0.9]])
    point, lo, hi = stats.probability_of_improvement(x, x, reps=200)
    assert point == pytest.approx(0.5)
    assert lo <= 0.5 <= hi
    assert stats.probability_of_improvement(x + 1, x, reps=50)[:3] == (1.0, 1.0, 1.0)
    # task 1: x beats y in 3 of 4 pairs; task 2: ties everywhere -> (0.75 + 0.5) / 2
    p = stats.probability_of_improvement([[1, 3], [2, 2]], [[0, 2], [2, 2]], reps=10)[0]
    assert p == pytest.approx(0.625)


def test_wilson():
    lo, hi = stats.wilson_interval(10, 20)
    assert (round(lo, 3), round(hi, 3)) == (0.299, 0.701)
    lo, hi = stats.wilson_interval(20, 20)
    assert hi == 1.0 and round(lo, 3) == 0.839
    assert all(math.isnan(v) for v in stats.wilson_interval(0, 0))


def test_task_bootstrap_interval_with_one_seed_per_task():
    from mp1bench.report.stats import task_bootstrap_ci, task_bootstrap_poi

    scores = np.array([[0.1], [0.5], [0.9], [0.3]])
    point, lo, hi = task_bootstrap_ci(scores, seed=0)
    assert point == pytest.approx(float(sps.trim_mean(scores.ravel(), 0.25)))
    assert lo < point < hi  # tasks differ: resampling them gives an interval
    assert task_bootstrap_ci(scores, seed=0) == (point, lo, hi)  # seeded
    p, plo, phi = task_bootstrap_poi(scores, scores * 0 + 0.4)
    assert p == pytest.approx(0.5) and 0.0 <= plo <= p <= phi <= 1.0


def test_poi_point_averages_each_tasks_pairwise_probability():
    # task 1: X's one run beats both of Y's (1.0); task 2: one win, one tie, one loss, one tie of
    # four pairs (0.5); ragged rows (runs per task differ) are allowed
    x = [np.array([0.9]), np.array([0.5, 0.2])]
    y = [np.array([0.1, 0.3]), np.array([0.2, 0.5])]
    assert stats.pairwise_poi(x[1], y[1]) == pytest.approx(0.5)
    assert stats.poi_point(x, y) == pytest.approx(0.75)
    assert stats.poi_point(y, x) == pytest.approx(0.25)  # P(Y > X) = 1 - P(X > Y)
    with pytest.raises(ValueError):
        stats.poi_point(x, y[:1])  # tasks of x and y must pair up
