"""Per-sample slip labels on hand-built traces: relative motion, incipient, no slip, edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.slip_study.labels import (
    INCIPIENT_WINDOW_S,
    REL_SPEED_THRESHOLD_M_S,
    incipient_labels,
    relative_motion_labels,
    slip_onsets_s,
)

T20 = np.arange(20) * 0.05  # 20 samples at 20 Hz: 0.00 .. 0.95 s


def test_relative_motion_is_speed_strictly_above_threshold():
    speed = [0.0, 2e-4, 4e-4, 1e-3, 1.1e-3, 5e-3, math.nan]  # creep, creep, at, above, slide, NaN
    assert relative_motion_labels(speed).tolist() == [False, False, False, False, True, True, False]
    assert REL_SPEED_THRESHOLD_M_S == 1e-3
    assert relative_motion_labels(speed, threshold_m_s=1e-4).tolist() == [
        False, True, True, True, True, True, False]


def test_relative_motion_matches_rig_label_definition():
    rng = np.random.default_rng(0)
    speed = rng.uniform(0, 3e-3, 500)
    np.testing.assert_array_equal(relative_motion_labels(speed), speed > 1e-3)


def test_relative_motion_no_slip_and_empty():
    assert not relative_motion_labels(np.full(80, 3e-4)).any()
    assert relative_motion_labels([]).shape == (0,)


def test_debounce_drops_short_runs_including_at_the_ends():
    slip = 5e-3
    speed = [slip, 0, slip, slip, 0, slip, 0, slip, slip, slip]
    out = relative_motion_labels(speed, min_samples=2)
    assert out.tolist() == [False, False, True, True, False, False, False, True, True, True]
    out3 = relative_motion_labels(speed, min_samples=3)
    assert out3.tolist() == [False] * 7 + [True] * 3


def test_relative_motion_rejects_bad_arguments():
    with pytest.raises(ValueError, match="1-D"):
        relative_motion_labels(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="threshold"):
        relative_motion_labels([0.0], threshold_m_s=0.0)
    with pytest.raises(ValueError, match="min_samples"):
        relative_motion_labels([0.0], min_samples=0)


def test_incipient_labels_five_samples_from_the_first_at_or_after_onset():
    assert INCIPIENT_WINDOW_S == 0.25
    on_grid = incipient_labels(T20, 0.30)
    assert np.flatnonzero(on_grid).tolist() == [6, 7, 8, 9, 10]
    between = incipient_labels(T20, 0.31)
    assert np.flatnonzero(between).tolist() == [7, 8, 9, 10, 11]


def test_incipient_at_the_very_start_and_end():
    assert np.flatnonzero(incipient_labels(T20, 0.0)).tolist() == [0, 1, 2, 3, 4]
    assert np.flatnonzero(incipient_labels(T20, 0.9)).tolist() == [18, 19]
    assert not incipient_labels(T20, 0.96).any()  # after the last sample


def test_incipient_no_slip_gives_no_label():
    assert not incipient_labels(T20, math.nan).any()
    assert not incipient_labels(T20, []).any()
    assert incipient_labels(T20, math.nan).shape == (20,)


def test_incipient_several_onsets_from_events():
    events = [(0.1, "slip"), (0.4, "stick"), (0.6, "slip")]
    onsets = slip_onsets_s(events)
    assert onsets == [0.1, 0.6]
    labels = incipient_labels(T20, onsets, window_s=0.1)
    assert np.flatnonzero(labels).tolist() == [2, 3, 12, 13]
    assert slip_onsets_s([]) == []


def test_incipient_rejects_bad_arguments():
    with pytest.raises(ValueError, match="window_s"):
        incipient_labels(T20, 0.2, window_s=0.0)
    with pytest.raises(ValueError, match="1-D"):
        incipient_labels(np.zeros((2, 2)), 0.2)
