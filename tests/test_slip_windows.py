"""Sliding windows, the paper's batch tags, the four input features, the streaming window."""

from __future__ import annotations

import numpy as np
import pytest

from bt_assembly.slip.windows import (
    StreamingWindow,
    feature_length,
    features,
    n_windows,
    sliding_windows,
    tag_windows,
    window_counts,
    window_end_indices,
)


def test_windows_are_a_read_only_view_in_time_order():
    x = np.arange(25.0)
    w = sliding_windows(x)
    assert w.shape == (6, 20)
    for i in range(6):
        np.testing.assert_array_equal(w[i], np.arange(i, i + 20))
    assert not w.flags.writeable
    assert np.shares_memory(w, x)
    with pytest.raises(ValueError):
        w[0, 0] = 1.0
    np.testing.assert_array_equal(window_end_indices(25), np.arange(19, 25))


def test_copy_is_writable_and_independent():
    x = np.arange(25.0)
    w = sliding_windows(x, copy=True)
    assert w.flags.writeable and w.flags.c_contiguous
    assert not np.shares_memory(w, x)
    w[0, 0] = -1.0
    assert x[0] == 0.0


def test_stride_and_short_traces():
    w = sliding_windows(np.arange(25.0), stride=2)
    assert w[:, 0].tolist() == [0.0, 2.0, 4.0]
    assert window_end_indices(25, stride=2).tolist() == [19, 21, 23]
    assert sliding_windows(np.arange(19.0)).shape == (0, 20)
    assert sliding_windows(np.arange(20.0)).shape == (1, 20)
    assert n_windows(19) == 0 and n_windows(20) == 1 and n_windows(25, stride=2) == 3
    with pytest.raises(ValueError, match="1-D"):
        sliding_windows(np.zeros((3, 30)))
    with pytest.raises(ValueError, match="window"):
        sliding_windows(np.zeros(30), window=0)


def test_tags_with_slip_at_the_end():
    labels = np.zeros(30, dtype=bool)
    labels[20:] = True  # the last 10 samples slip
    # window i covers samples i..i+19, so it holds i slip flags
    assert window_counts(labels).tolist() == list(range(11))
    assert np.flatnonzero(tag_windows(labels, kind="rel_motion_10")).tolist() == [10]
    assert np.flatnonzero(tag_windows(labels, kind="rel_motion_5")).tolist() == [5, 6, 7, 8, 9, 10]


def test_tags_with_slip_at_the_start():
    labels = np.zeros(30, dtype=bool)
    labels[:10] = True
    assert np.flatnonzero(tag_windows(labels, kind="rel_motion_10")).tolist() == [0]
    assert np.flatnonzero(tag_windows(labels, kind="rel_motion_5")).tolist() == [0, 1, 2, 3, 4, 5]
    incipient = np.zeros(30, dtype=bool)
    incipient[:2] = True  # window 1 holds only sample 1
    assert np.flatnonzero(tag_windows(incipient, kind="incipient_2")).tolist() == [0]


def test_incipient_tag_of_a_five_sample_label():
    incipient = np.zeros(60, dtype=bool)
    incipient[30:35] = True
    tags = tag_windows(incipient, kind="incipient_2")
    # windows ending at samples 31 .. 52 hold at least 2 of samples 30..34
    assert (window_end_indices(60)[tags]).tolist() == list(range(31, 53))


def test_tags_no_slip_short_trace_and_bad_kind():
    assert not tag_windows(np.zeros(40, dtype=bool), kind="rel_motion_5").any()
    assert tag_windows(np.ones(19, dtype=bool)).shape == (0,)
    with pytest.raises(ValueError, match="unknown tag kind"):
        tag_windows(np.zeros(40), kind="rel_motion_7")
    with pytest.raises(ValueError, match="needs 10 flags"):
        tag_windows(np.zeros(40), window=8, kind="rel_motion_10")


def test_features_on_a_tiny_window():
    w = np.array([[1.0, 2.0, 4.0, 3.0], [2.0, 2.0, 2.0, 2.0]])
    np.testing.assert_array_equal(features(w, "force"), w)
    np.testing.assert_allclose(features(w, "normalized_force"),
                               [[0, 1 / 3, 1, 2 / 3], [0, 0, 0, 0]])
    np.testing.assert_allclose(features(w, "gradient"), [[20, 40, -20], [0, 0, 0]])
    np.testing.assert_allclose(features(w, "normalized_gradient"),
                               [[20 / 3, 40 / 3, -20 / 3], [0, 0, 0]])
    np.testing.assert_allclose(features(w[0], "gradient", sample_rate_hz=10.0), [10, 20, -10])


def test_features_shapes_and_invariances():
    rng = np.random.default_rng(1)
    w = sliding_windows(rng.normal(2.0, 0.1, 60))
    assert features(w, "force").shape == (41, 20)
    for kind in ("gradient", "normalized_gradient"):
        assert features(w, kind).shape == (41, 19) == (41, feature_length(kind))
    normalized = features(w, "normalized_force")
    assert normalized.min() == 0.0 and normalized.max() == 1.0
    # offset and gain do not change the normalized features
    np.testing.assert_allclose(features(3.0 * w + 0.5, "normalized_gradient"),
                               features(w, "normalized_gradient"), atol=1e-9)
    with pytest.raises(ValueError, match="unknown feature"):
        features(w, "fft")
    with pytest.raises(ValueError, match="at least 2"):
        features(np.ones((3, 1)), "gradient")


def test_streaming_window_equals_batch_windows():
    rng = np.random.default_rng(2)
    x = rng.normal(1.0, 0.2, 67)
    batch = sliding_windows(x)
    stream = StreamingWindow(20)
    for k, sample in enumerate(x):
        stream.push(float(sample))
        assert stream.ready == (k >= 19)
        if stream.ready:
            np.testing.assert_array_equal(stream.current, batch[k - 19])
    assert stream.count == 67


def test_streaming_window_before_full_reset_and_no_copies():
    stream = StreamingWindow(3)
    stream.push(1.0)
    assert not stream.ready
    assert np.isnan(stream.current[:2]).all() and stream.current[2] == 1.0
    for value in (2.0, 3.0, 4.0):
        stream.push(value)
    view = stream.current
    assert view.tolist() == [2.0, 3.0, 4.0]
    assert not view.flags.writeable
    for value in (5.0, 6.0, 7.0):  # one full turn: the same preallocated view comes back
        stream.push(value)
    assert stream.current is view
    assert view.tolist() == [5.0, 6.0, 7.0]
    stream.reset()
    assert stream.count == 0 and not stream.ready and np.isnan(stream.current).all()
