"""The tags' bound on latency against specificity, on hand-built records and by brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.slip.aggregators import aggregate
from bt_assembly.slip.windows import tag_windows
from bt_assembly.slip_study.feasibility import (
    AlarmRequirement,
    alarm_cost,
    alarm_requirement,
    dataset_latency_bound,
    latency_bound,
)
from bt_assembly.slip_study.metrics import detection_latency_s

VOTE = AlarmRequirement(7, 10)
N, ONSET = 60, 30  # samples; the slip starts at sample 30 (1.5 s) and lasts to the end


def record(onset: int | None = ONSET, n: int = N, kind: str = "rel_motion_10"):
    """Tags, instants and onset of a record slipping from sample ``onset`` on."""
    labels = np.zeros(n, dtype=bool)
    if onset is not None:
        labels[onset:] = True
    t = np.arange(n) / 20.0
    return tag_windows(labels, 20, kind), t, (onset / 20.0 if onset is not None else math.nan)


def test_requirements_of_the_aggregators():
    assert alarm_requirement("vote") == AlarmRequirement(7, 10)
    assert alarm_requirement("vote", window=5, threshold=3) == AlarmRequirement(3, 5)
    assert alarm_requirement("cusum") == AlarmRequirement(4)  # 2 / (1 - 0.5)
    assert alarm_requirement("cusum", drift=0.6, threshold=2.0) == AlarmRequirement(5)
    with pytest.raises(ValueError, match="no bound in flags"):
        alarm_requirement("cusum", drift=0.25)
    with pytest.raises(ValueError, match="unknown aggregator"):
        alarm_requirement("median")
    with pytest.raises(ValueError, match="span"):
        AlarmRequirement(7, 5)


def test_cost_by_hand():
    tags, t, onset = record()
    # rel-motion(10) tags the windows ending at sample 39 and later; before 0.4 s (ticks
    # 30-37) every window the vote sees is no-slip: 7 of them must be flagged.
    assert alarm_cost(tags, t, onset, 0.4, VOTE) == 7
    # Tick 44 (0.70 s) sees the slip windows ending at 39-44: 6, one more is needed.
    assert alarm_cost(tags, t, onset, 0.75, VOTE) == 1
    # Tick 45 (0.75 s) sees 7 slip windows.
    assert alarm_cost(tags, t, onset, 0.8, VOTE) == 0
    # rel-motion(5): slip windows end at 34 and later; tick 37 sees 4 of them.
    tags5, _, _ = record(kind="rel_motion_5")
    assert alarm_cost(tags5, t, onset, 0.4, VOTE) == 3
    # The CUSUM counts since its reset.
    assert alarm_cost(tags, t, onset, 0.2, AlarmRequirement(4)) == 4
    assert alarm_cost(tags, t, onset, 0.55, AlarmRequirement(4)) == 2


def test_cost_counts_only_the_ticks_in_the_span():
    tags = np.array([True, False, False, False, False])  # 24 samples, windows of 20
    t = np.arange(24) / 20.0
    # In time: ticks 22 and 23 (windows 3 and 4); a span of 3 no longer sees window 0.
    assert alarm_cost(tags, t, 1.1, 0.2, AlarmRequirement(2, 3)) == 2
    assert alarm_cost(tags, t, 1.1, 0.2, AlarmRequirement(2, 4)) == 1
    assert alarm_cost(tags, t, 1.1, 0.2, AlarmRequirement(2)) == 1


def test_cost_without_slip_or_time():
    tags, t, onset = record(None)
    assert math.isnan(alarm_cost(tags, t, onset, 0.4, VOTE))
    # A slip starting before the first full window: the vote has too few ticks behind it.
    tags, t, onset = record(onset=5)
    assert alarm_cost(tags, t, onset, 0.3, VOTE) == math.inf
    with pytest.raises(ValueError, match="do not fit"):
        alarm_cost(tags[:-1], t, onset, 0.4, VOTE)


def test_the_bound_holds_and_is_reached():
    """Random flags: every in-time alarm of the real vote flags at least the bound's no-slip
    windows, and flagging the bound's cheapest windows plus every slip window reaches it."""
    tags, t, onset = record()
    rng = np.random.default_rng(0)
    for latency in (0.4, 0.6, 0.75):
        bound = alarm_cost(tags, t, onset, latency, VOTE)
        for _ in range(300):
            flags = rng.random(len(tags)) < rng.uniform(0.2, 0.9)
            ticks = np.concatenate((np.zeros(19, dtype=bool), flags))
            alarm = aggregate("vote", ticks)
            index = np.flatnonzero(alarm & (t >= onset))
            if index.size and t[index[0]] - onset < latency:
                seen = flags[:index[0] - 18]
                assert np.count_nonzero(seen & ~tags[:len(seen)]) >= bound
        # Reached: flag every slip window and the bound's count of no-slip windows just
        # before the cheapest in-time tick.
        flags = tags.copy()
        last = int(np.flatnonzero(t - onset < latency)[-1]) - 19
        no_slip = np.flatnonzero(~tags[last - 9:last + 1]) + last - 9
        flags[no_slip[len(no_slip) - int(bound):]] = True
        ticks = np.concatenate((np.zeros(19, dtype=bool), flags))
        assert detection_latency_s(aggregate("vote", ticks), onset, t) < latency
        assert np.count_nonzero(flags & ~tags) == bound


def test_latency_bound_over_records():
    records = [record(), record(onset=50), record(None)]
    result = latency_bound(records, 0.75, VOTE)
    no_slip = sum(int(np.count_nonzero(~r[0])) for r in records)
    assert result["slipping_records"] == 2 and result["needed_in_time"] == 1
    assert result["no_slip_windows"] == no_slip
    assert result["min_false_positives"] == 1
    assert result["max_specificity"] == pytest.approx(1 - 1 / no_slip)
    # Onset at sample 50: the record ends 0.5 s later, with one slip window.
    assert result["cost_counts"] == {"1": 1, "6": 1}
    for unreachable in ([record(None)], [record(onset=5)] * 2):
        none = latency_bound(unreachable, 0.75, VOTE)
        assert none["min_false_positives"] is None and none["max_specificity"] is None
    assert latency_bound([record(onset=5)], 0.75, VOTE)["cost_counts"] == {"inf": 1}


class _TinyDataset:
    """Two 4 s records at 20 Hz: one slipping at 10 mm/s from 1.5 s on, one still."""

    def __init__(self, n: int = 80):
        self.t_20hz_s = np.tile(np.arange(n) / 20.0, (2, 1))
        self.onset_s = np.array([1.5, math.nan])
        self.rel_speed_20hz_m_s = np.zeros((2, n))
        self.rel_speed_20hz_m_s[0, 30:] = 0.01

    def __len__(self) -> int:
        return 2


def test_dataset_latency_bound_reads_a_dataset():
    result = dataset_latency_bound(_TinyDataset(), 0.4, {"kind": "vote", "window": 10,
                                                         "threshold": 7})
    assert result["tagging"] == "rel_motion_10" and result["aggregator"]["kind"] == "vote"
    assert result["min_false_positives"] == 7
    # The still record's 61 windows, and the slipping one's 20 ending before sample 39.
    assert result["no_slip_windows"] == 61 + 20
    cusum = dataset_latency_bound(_TinyDataset(), 0.2, {"kind": "cusum"}, tagging="rel_motion_5")
    assert cusum["min_false_positives"] == 4 and cusum["tagging"] == "rel_motion_5"
