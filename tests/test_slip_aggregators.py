"""Slip-flag aggregators: the paper's vote, CUSUM on the probability, batch helper, tuning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.slip.aggregators import (
    AGGREGATORS,
    CusumAggregator,
    VoteAggregator,
    aggregate,
    calibrate_cusum_threshold,
    make_aggregator,
)
from bt_assembly.slip_study.metrics import false_alarms_per_minute
from bt_assembly.vocabulary.params import Param


def first_true(flags) -> int:
    hits = np.flatnonzero(flags)
    return int(hits[0]) if hits.size else -1


def test_vote_triggers_on_the_seventh_flag_in_a_row():
    vote = VoteAggregator()
    assert (vote.window, vote.threshold) == (10, 7)
    out = [vote.update(True) for _ in range(8)]
    assert out == [False] * 6 + [True, True]
    assert vote.evidence == pytest.approx(8 / 7)  # its progress: 1 and above declares
    vote.reset()
    assert vote.evidence == 0.0


def test_vote_counts_the_last_ten_and_is_not_latched():
    vote = VoteAggregator()
    for _ in range(10):
        vote.update(True)
    # 9, 8, 7 set flags remain: still slip; 6: not
    assert [vote.update(False) for _ in range(4)] == [True, True, True, False]
    vote.reset()
    alternating = [vote.update(k % 2 == 0) for k in range(40)]  # 5 of 10: never
    assert not any(alternating)
    vote.reset()
    pattern = [True] * 6 + [False, True]  # the 7th set flag within ten
    assert [vote.update(f) for f in pattern][-1] is True


def test_vote_treats_nan_as_no_flag_and_numpy_bools():
    vote = VoteAggregator(window=3, threshold=2)
    assert vote.update(math.nan) is False
    assert vote.update(np.True_) is False
    assert vote.update(np.True_) is True


def test_declarations_and_registry():
    for cls in (VoteAggregator, CusumAggregator):
        assert all(isinstance(p, Param) for p in cls.PARAMS)
        assert AGGREGATORS[cls.name] is cls
    assert [p.name for p in VoteAggregator.PARAMS] == ["window", "threshold"]
    assert [p.name for p in CusumAggregator.PARAMS] == ["drift", "threshold"]
    assert isinstance(make_aggregator("cusum", threshold=3.0), CusumAggregator)
    with pytest.raises(ValueError, match="threshold"):
        VoteAggregator(window=5, threshold=6)
    with pytest.raises(ValueError, match="unknown parameter"):
        VoteAggregator(size=10)
    with pytest.raises(ValueError, match="drift"):
        CusumAggregator(drift=1.5)
    with pytest.raises(ValueError, match="unknown aggregator"):
        make_aggregator("median")


def test_cusum_hand_computed():
    cusum = CusumAggregator(drift=0.5, threshold=2.0)
    assert [cusum.update(1.0) for _ in range(4)] == [False, False, False, True]
    assert cusum.statistic == 2.0 and cusum.evidence == 1.0
    assert cusum.update(1.0) is True and cusum.statistic == 2.0  # capped
    assert cusum.update(0.4) is False and cusum.statistic == pytest.approx(1.9)
    assert cusum.update(math.nan) is False and cusum.statistic == pytest.approx(1.9)
    cusum.reset()
    assert cusum.statistic == 0.0
    # a step to 0.8 adds 0.3 per tick: declared on the 7th
    assert first_true([cusum.update(0.8) for _ in range(10)]) == 6
    cusum.reset()
    assert not any(cusum.update(0.49) for _ in range(1000))


def test_batch_aggregate_equals_streaming():
    rng = np.random.default_rng(3)
    probabilities = rng.uniform(0, 1, 300) ** 0.7
    for kind in ("vote", "cusum"):
        aggregator = make_aggregator(kind)
        if kind == "vote":
            streamed = [aggregator.update(p >= 0.5) for p in probabilities]
        else:
            streamed = [aggregator.update(p) for p in probabilities]
        np.testing.assert_array_equal(aggregate(kind, probabilities), streamed)
    flags = probabilities >= 0.5
    np.testing.assert_array_equal(aggregate("vote", flags), aggregate("vote", probabilities))
    with_nan = np.array([np.nan, 1.0, 1.0])
    assert aggregate("vote", with_nan, window=3, threshold=2).tolist() == [False, False, True]


def stable_noise(rng, n):
    """Stable-grasp probabilities: mostly low, with marginal false positives (p 0.5-0.7)."""
    p = rng.beta(1.0, 9.0, n)
    marginal = rng.random(n) < 0.02
    p[marginal] = rng.uniform(0.5, 0.7, marginal.sum())
    return p


def test_cusum_is_earlier_than_the_vote_on_a_step():
    rng = np.random.default_rng(4)
    p = np.concatenate([rng.beta(1.0, 9.0, 100), rng.uniform(0.9, 1.0, 40)])
    vote = first_true(aggregate("vote", p)) - 100
    cusum = first_true(aggregate("cusum", p)) - 100
    assert vote == 6  # the 7th tick of slip
    assert 0 <= cusum < vote
    assert cusum <= 4


def test_no_alarm_on_a_long_stable_stretch_of_low_probability_noise():
    rng = np.random.default_rng(5)
    p = rng.beta(1.0, 9.0, 20 * 60 * 20)  # 20 minutes at 20 Hz
    stable = np.zeros(p.shape, dtype=bool)
    assert false_alarms_per_minute(aggregate("cusum", p), stable) == 0.0
    assert false_alarms_per_minute(aggregate("vote", p), stable) == 0.0


def test_calibrated_cusum_matches_the_vote_and_is_faster():
    rng = np.random.default_rng(6)
    traces = [stable_noise(rng, 1200) for _ in range(10)]  # 10 minutes of stable grasp
    stable = np.zeros(1200, dtype=bool)
    vote_rate = np.mean([false_alarms_per_minute(aggregate("vote", t), stable) for t in traces])
    assert vote_rate == 0.0
    threshold = calibrate_cusum_threshold(traces, vote_rate)
    for t in traces:
        assert not aggregate("cusum", t, threshold=threshold).any()
    assert any(aggregate("cusum", t, threshold=threshold - 0.01).any() for t in traces)
    step = np.concatenate([stable_noise(rng, 100), rng.uniform(0.9, 1.0, 40)])
    assert first_true(aggregate("cusum", step, threshold=threshold)) - 100 < \
        first_true(aggregate("vote", step)) - 100
    with pytest.raises(ValueError, match="at least one"):
        calibrate_cusum_threshold([], 0.0)
