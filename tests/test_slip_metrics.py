"""Metrics on hand-computed confusion matrices and crafted flag sequences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.slip_study.metrics import (
    ConfusionMatrix,
    detection_latency_s,
    false_alarm_count,
    false_alarms_per_minute,
    slip_distance_at_detection_m,
    stable_mask,
    wilson_interval,
)

T40 = np.arange(40) * 0.05


def test_confusion_matrix_from_predictions():
    pred = [1, 1, 0, 0, 1, 0, 1, 0]
    true = [1, 0, 0, 1, 1, 0, 0, 0]
    cm = ConfusionMatrix.from_predictions(pred, true)
    assert (cm.tp, cm.fp, cm.tn, cm.fn) == (2, 2, 3, 1)
    assert cm.n == 8 and cm.positives == 3 and cm.negatives == 5
    assert cm.sensitivity == pytest.approx(2 / 3)
    assert cm.specificity == pytest.approx(3 / 5)
    assert cm.accuracy == pytest.approx(5 / 8)
    assert cm.precision == pytest.approx(2 / 4)
    assert cm.as_dict()["tn"] == 3


def test_empty_denominators_are_nan():
    empty = ConfusionMatrix.from_predictions([], [])
    assert empty.n == 0
    for value in (empty.sensitivity, empty.specificity, empty.accuracy, empty.precision):
        assert math.isnan(value)
    stable = ConfusionMatrix.from_predictions([0, 0, 0], [0, 0, 0])
    assert math.isnan(stable.sensitivity) and math.isnan(stable.precision)
    assert stable.specificity == 1.0
    assert all(math.isnan(v) for v in stable.interval("sensitivity"))


def test_pooling_and_validation():
    a = ConfusionMatrix(tp=1, fp=0, tn=3, fn=1)
    b = ConfusionMatrix(tp=3, fp=1, tn=1, fn=0)
    assert a + b == ConfusionMatrix(tp=4, fp=1, tn=4, fn=1)
    assert (a + b).sensitivity == pytest.approx(0.8)
    with pytest.raises(ValueError, match="differ in length"):
        ConfusionMatrix.from_predictions([1, 0], [1])
    with pytest.raises(ValueError):
        ConfusionMatrix(tp=-1)
    with pytest.raises(ValueError, match="unknown metric"):
        a.interval("f1")


def test_wilson_interval_known_values():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=5e-4)
    assert high == pytest.approx(0.9433, abs=5e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 3.8416 / 13.8416), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((10 / 13.8416, 1.0), abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    for n in (1, 3, 7, 1000, 12345):  # the interval holds the proportion, exactly at the ends
        assert wilson_interval(n, n)[1] == 1.0 and wilson_interval(0, n)[0] == 0.0
    cm = ConfusionMatrix(tp=8, fn=2, tn=5)
    assert cm.interval("sensitivity") == wilson_interval(8, 10)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_false_alarms_per_minute_counts_runs_on_stable_samples():
    labels = np.zeros(1300, dtype=bool)
    labels[1200:] = True  # one minute of stable grasp at 20 Hz, then slip
    flags = np.zeros(1300, dtype=bool)
    flags[10:15] = True     # one alarm, five samples long
    flags[100] = True       # one alarm
    flags[500:520] = True   # one alarm
    flags[1250:1260] = True  # during the slip: a detection, not a false alarm
    assert false_alarm_count(flags, labels) == 3
    assert false_alarms_per_minute(flags, labels) == pytest.approx(3.0)
    assert false_alarms_per_minute(flags, labels, sample_rate_hz=10.0) == pytest.approx(1.5)
    flags[1190:1205] = True  # raised on the stable grasp, before the slip: a false alarm
    assert false_alarms_per_minute(flags, labels) == pytest.approx(4.0)
    flags[0] = True  # a run at the very start counts
    assert false_alarm_count(flags, labels) == 5


def test_a_detection_that_outlasts_the_slip_is_not_a_false_alarm():
    labels = np.zeros(100, dtype=bool)
    labels[40:60] = True
    flags = np.zeros(100, dtype=bool)
    flags[45:70] = True  # raised during the slip, still up after it ended
    assert false_alarm_count(flags, labels) == 0
    flags[75:80] = True  # raised again 16 samples after the slip: false, unless still settling
    assert false_alarm_count(flags, labels) == 1
    assert false_alarm_count(flags, labels, settle_samples=19) == 0
    assert false_alarm_count(flags, labels, settle_samples=16) == 0  # slip at 59, 75 - 16
    assert false_alarm_count(flags, labels, settle_samples=15) == 1
    # stable time shrinks by the settling samples after the slip
    assert false_alarms_per_minute(flags, labels, settle_samples=19) == 0.0
    assert false_alarms_per_minute(flags, labels) == pytest.approx(1 / (80 / 20 / 60))


def test_stable_mask_waits_for_the_slip_to_leave_the_window():
    labels = np.array([0, 1, 0, 0, 0, 1, 0, 0, 0, 0], dtype=bool)
    assert stable_mask(labels).tolist() == (~labels).tolist()
    assert stable_mask(labels, 2).tolist() == [True, False, False, False, True,
                                               False, False, False, True, True]
    assert stable_mask(np.zeros(3, dtype=bool), 5).all()
    with pytest.raises(ValueError, match="settle_samples"):
        stable_mask(labels, -1)


def test_false_alarms_without_stable_samples_is_nan():
    assert math.isnan(false_alarms_per_minute([True, False], [True, True]))
    assert math.isnan(false_alarms_per_minute([], []))
    assert false_alarms_per_minute([False] * 20, [False] * 20) == 0.0


def test_detection_latency_ignores_flags_before_onset():
    flags = np.zeros(40, dtype=bool)
    flags[5] = True   # t = 0.25, before the onset: a false alarm
    flags[25] = True  # t = 1.25
    assert detection_latency_s(flags, 1.02, T40) == pytest.approx(0.23)
    flags[20] = True  # exactly at the onset instant
    assert detection_latency_s(flags, 1.0, T40) == 0.0
    assert math.isnan(detection_latency_s(flags, 1.96, T40))  # never flagged after it
    assert math.isnan(detection_latency_s(flags, math.nan, T40))  # no slip
    with pytest.raises(ValueError, match="differ in length"):
        detection_latency_s(flags, 1.0, T40[:10])


def test_slip_distance_at_detection_from_the_onset():
    onset = 1.0
    disp = 0.002 + 0.01 * np.clip(T40 - onset, 0.0, None)  # 2 mm of creep, then 10 mm/s
    flags = np.zeros(40, dtype=bool)
    flags[26] = True  # t = 1.30
    assert slip_distance_at_detection_m(flags, onset, T40, disp) == pytest.approx(0.003)
    # an onset between samples: d(onset) interpolated (here d is linear, so exactly)
    assert slip_distance_at_detection_m(flags, 1.02, T40, 0.01 * T40) == pytest.approx(0.0028)
    assert math.isnan(slip_distance_at_detection_m(np.zeros(40), onset, T40, disp))
    assert math.isnan(slip_distance_at_detection_m(flags, math.nan, T40, disp))
