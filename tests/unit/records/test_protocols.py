"""The paper's scoring protocol: top-5 of a run's evaluations, then mean and std over seeds
(population std by default), then the mean over tasks of means and of stds."""

import math

import numpy as np
import pytest

from mp1bench.records import protocols


def test_top5_final_best():
    rates = [0.1, 0.9, 0.5, 0.7, 0.3, 0.8]  # six evaluations: top 5 drops only the worst
    assert protocols.paper_top5(rates) == pytest.approx((0.9 + 0.8 + 0.7 + 0.5 + 0.3) / 5)
    assert protocols.paper_top5([0.2, 0.4]) == pytest.approx(0.3)
    assert protocols.final(rates) == 0.8
    assert protocols.best(rates) == 0.9
    with pytest.raises(ValueError):
        protocols.paper_top5([])


def test_aggregate_seeds_and_tasks():
    mean, std = protocols.aggregate_seeds([0.6, 0.8, 1.0])
    assert mean == pytest.approx(0.8)
    assert std == pytest.approx(math.sqrt(0.08 / 3))  # population std (ddof=0)
    assert protocols.aggregate_seeds([0.6, 0.8, 1.0], ddof=1)[1] == pytest.approx(0.2)
    assert protocols.aggregate_seeds([0.5, float("nan")]) == (0.5, 0.0)
    assert all(math.isnan(v) for v in protocols.aggregate_seeds([]))
    assert protocols.aggregate_tasks([10, 20, np.nan], [1, 3, np.nan]) == (15.0, 2.0)
