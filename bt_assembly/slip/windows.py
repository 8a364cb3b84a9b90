"""Sliding windows over a 20 Hz force trace, the paper's batch tags and its four input features.

The paper (section III-E a) classifies a sliding "batch" of 20 normal-force samples (1 s at
20 Hz) and tags it from the per-sample labels of :mod:`bt_assembly.slip_study.labels`:

========================  ==========================================================
``kind``                  the window is tagged slip when ...
========================  ==========================================================
``"rel_motion_10"``       at least 10 of its 20 relative-motion flags are set
``"rel_motion_5"``        at least 5 of its 20 relative-motion flags are set
``"incipient_2"``         at least 2 of its 20 incipient flags are set
========================  ==========================================================

Alignment: window ``i`` (stride ``s``, length ``w``) covers samples ``i*s .. i*s + w - 1`` and
belongs to the instant of its **last** sample (:func:`window_end_indices`), the instant at which
a streaming detector has seen it; its tag counts the labels of the same samples.

Features (:func:`features`), per window, causal (they use the window's own samples only, so
streaming and batch give the same values):

- ``"force"``: the samples, in N.
- ``"normalized_force"``: per-window min-max, ``(x - min) / (max - min)``, in [0, 1]; a
  constant window (range under :data:`FLAT_RANGE_N`) maps to all zeros. Min-max rather than
  z-score because its output is bounded (an LSTM's gates saturate on large inputs, and a
  z-scored window with one step in it reaches about +/- 4), it removes the load cell's offset
  and the grip level alike, and it is the usual meaning of "normalized" where the paper does
  not say. Per window rather than per trace because a per-trace range would use samples from
  the future (the whole slide) that a streaming detector does not have. Both per-window
  normalizations blow a flat noisy window up to full scale; that loss of the absolute level is
  consistent with the paper's normalized-force models failing on its real data (Table III,
  rows 4-6).
- ``"gradient"``: first difference times the sample rate, ``(x[k+1] - x[k]) * 20 Hz``, in N/s;
  **length w - 1** (19): no sample is invented (a leading 0 would be a fake "flat" step at
  every window's start that a model could learn to rely on).
- ``"normalized_gradient"``: the gradient of the normalized force (the paper's model 8 is
  "Gradient of Normalised force"), ``diff(normalized_force) * 20 Hz``, in 1/s, length w - 1,
  values in [-20, 20] at 20 Hz; zeros for a constant window.

:class:`StreamingWindow` keeps the last ``w`` samples of a stream for the slip guard's hot path
and returns them in time order without copying.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

#: Samples per window in the paper (1 s at 20 Hz).
WINDOW = 20
#: The load cell's output rate, in Hz.
SAMPLE_RATE_HZ = 20.0
#: Minimum number of set flags for each tag kind, in a window of 20.
TAG_MIN_FLAGS: dict[str, int] = {"rel_motion_10": 10, "rel_motion_5": 5, "incipient_2": 2}
#: The input features of the paper's LSTM.
FEATURE_KINDS = ("force", "normalized_force", "gradient", "normalized_gradient")
#: A window whose max - min is below this (in N) counts as constant for the normalization.
FLAT_RANGE_N = 1e-12

TagKind = Literal["rel_motion_10", "rel_motion_5", "incipient_2"]
FeatureKind = Literal["force", "normalized_force", "gradient", "normalized_gradient"]


def _check_window(window: int, stride: int) -> None:
    if not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a positive int, got {window!r}")
    if not isinstance(stride, int | np.integer) or stride < 1:
        raise ValueError(f"stride must be a positive int, got {stride!r}")


def n_windows(n_samples: int, window: int = WINDOW, stride: int = 1) -> int:
    """Number of complete windows in a trace of ``n_samples`` (0 when it is shorter than one)."""
    _check_window(window, stride)
    return 0 if n_samples < window else (n_samples - window) // stride + 1


def window_end_indices(n_samples: int, window: int = WINDOW, stride: int = 1) -> np.ndarray:
    """Index of the last sample of each window (the sample whose instant the window belongs to).

    Args:
        n_samples: length of the trace.
        window: samples per window.
        stride: samples between the starts of consecutive windows.

    Returns:
        Integer array of shape (n_windows,): ``i * stride + window - 1``.
    """
    return np.arange(n_windows(n_samples, window, stride)) * stride + window - 1


def sliding_windows(x: np.ndarray | Sequence[float], window: int = WINDOW, stride: int = 1,
                    copy: bool = False) -> np.ndarray:
    """All complete windows of a 1-D trace, oldest sample first in each row.

    Args:
        x: the trace, shape (n,) (e.g. ``RigTrace.out_20hz_n``, in N).
        window: samples per window.
        stride: samples between the starts of consecutive windows.
        copy: False (default): a **read-only view** into ``x`` made with
            :func:`numpy.lib.stride_tricks.sliding_window_view`: no data are copied (a trace of
            n samples gives n - 19 windows for the memory of n), but rows overlap in memory, so
            writing is refused and changing ``x`` changes the windows. True: a C-contiguous,
            writable float64 copy of shape (n_windows, window) (for a training set, torch, or
            code that writes in place).

    Returns:
        Array of shape (n_windows, window), row ``i`` = ``x[i*stride : i*stride + window]``;
        shape (0, window) when the trace is shorter than one window.

    Raises:
        ValueError: ``x`` is not 1-D, or ``window`` / ``stride`` is not a positive int.
    """
    _check_window(window, stride)
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {arr.shape}")
    if arr.shape[0] < window:
        return np.zeros((0, window))
    view = np.lib.stride_tricks.sliding_window_view(arr, window)[::stride]
    return np.ascontiguousarray(view) if copy else view


def window_counts(labels: np.ndarray | Sequence[bool], window: int = WINDOW,
                  stride: int = 1) -> np.ndarray:
    """Number of set labels in each window, aligned with :func:`sliding_windows`.

    Args:
        labels: per-sample labels, shape (n,), boolean or 0/1.
        window: samples per window.
        stride: samples between the starts of consecutive windows.

    Returns:
        Integer array of shape (n_windows,).
    """
    _check_window(window, stride)
    flags = np.asarray(labels)
    if flags.ndim != 1:
        raise ValueError(f"labels must be 1-D, got shape {flags.shape}")
    if flags.shape[0] < window:
        return np.zeros(0, dtype=np.int64)
    cumulative = np.concatenate(([0], np.cumsum(flags.astype(bool), dtype=np.int64)))
    starts = np.arange(n_windows(flags.shape[0], window, stride)) * stride
    return cumulative[starts + window] - cumulative[starts]


def tag_windows(labels: np.ndarray | Sequence[bool], window: int = WINDOW,
                kind: TagKind = "rel_motion_10", stride: int = 1) -> np.ndarray:
    """The paper's batch tags: a window is slip when enough of its per-sample flags are set.

    Args:
        labels: per-sample labels, shape (n,): relative-motion labels for ``"rel_motion_10"``
            and ``"rel_motion_5"``, incipient labels for ``"incipient_2"`` (the function cannot
            tell which it was given).
        window: samples per window. The minimum counts (:data:`TAG_MIN_FLAGS`) are the
            paper's for 20 and are not rescaled for other lengths.
        kind: the tagging criterion (see the module docstring).
        stride: samples between the starts of consecutive windows.

    Returns:
        Boolean array of shape (n_windows,), aligned with :func:`sliding_windows`; empty when
        the trace is shorter than one window.

    Raises:
        ValueError: an unknown ``kind``, or a minimum count larger than ``window``.
    """
    if kind not in TAG_MIN_FLAGS:
        raise ValueError(f"unknown tag kind {kind!r}; known: {', '.join(TAG_MIN_FLAGS)}")
    minimum = TAG_MIN_FLAGS[kind]
    if minimum > window:
        raise ValueError(f"tag {kind!r} needs {minimum} flags, more than a window of {window}")
    return window_counts(labels, window, stride) >= minimum


def feature_length(kind: FeatureKind, window: int = WINDOW) -> int:
    """Length of one window's features: ``window`` for forces, ``window - 1`` for gradients."""
    if kind not in FEATURE_KINDS:
        raise ValueError(f"unknown feature kind {kind!r}; known: {', '.join(FEATURE_KINDS)}")
    return window - 1 if kind in ("gradient", "normalized_gradient") else window


def _min_max(w: np.ndarray) -> np.ndarray:
    low = w.min(axis=-1, keepdims=True)
    span = w.max(axis=-1, keepdims=True) - low
    flat = span < FLAT_RANGE_N
    return np.where(flat, 0.0, (w - low) / np.where(flat, 1.0, span))


def features(windows: np.ndarray, kind: FeatureKind = "force",
             sample_rate_hz: float = SAMPLE_RATE_HZ) -> np.ndarray:
    """One of the paper's four network inputs, computed per window.

    Args:
        windows: force windows in N, shape (n, w) (or (w,) for a single window), oldest first.
        kind: ``"force"`` (N), ``"normalized_force"`` (per-window min-max, in [0, 1]),
            ``"gradient"`` (first difference times ``sample_rate_hz``, N/s, length w - 1) or
            ``"normalized_gradient"`` (gradient of the normalized force, 1/s, length w - 1);
            see the module docstring for the definitions and why.
        sample_rate_hz: the rate the windows were sampled at, in Hz.

    Returns:
        float64 array of shape (n, feature_length(kind, w)) (or 1-D for a 1-D input). For
        ``"force"`` it is ``windows`` itself when that is already float64 (possibly a read-only
        view); every other kind is a new array.

    Raises:
        ValueError: an unknown ``kind``, a window shorter than 2 samples for a gradient, or a
            non-positive sample rate.
    """
    w = np.asarray(windows, dtype=float)
    if kind not in FEATURE_KINDS:
        raise ValueError(f"unknown feature kind {kind!r}; known: {', '.join(FEATURE_KINDS)}")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be > 0, got {sample_rate_hz}")
    if kind == "force":
        return w
    if kind == "normalized_force":
        return _min_max(w)
    if w.shape[-1] < 2:
        raise ValueError(f"a gradient needs windows of at least 2 samples, got {w.shape[-1]}")
    if kind == "gradient":
        return np.diff(w, axis=-1) * sample_rate_hz
    return np.diff(_min_max(w), axis=-1) * sample_rate_hz


class StreamingWindow:
    """The last ``window`` samples of a stream, in time order, without copying on the hot path.

    A preallocated double buffer of ``2 * window`` floats: each sample is written twice, at
    ``k`` and ``k + window``, so the current window is always the contiguous slice
    ``buffer[k : k + window]``. The ``window`` possible slices are read-only views made once in
    the constructor, so :meth:`push` and :attr:`current` allocate nothing.

    Example:
        >>> stream = StreamingWindow(3)
        >>> for force_n in (1.0, 2.0, 3.0, 4.0):
        ...     stream.push(force_n)
        >>> stream.current.tolist()
        [2.0, 3.0, 4.0]

    Attributes:
        window: samples per window.
    """

    __slots__ = ("_buffer", "_count", "_next", "_views", "window")

    def __init__(self, window: int = WINDOW) -> None:
        _check_window(window, 1)
        self.window = int(window)
        self._buffer = np.full(2 * self.window, np.nan)
        views = []
        for k in range(self.window):
            view = self._buffer[k:k + self.window]
            view.flags.writeable = False
            views.append(view)
        self._views = tuple(views)
        self._next = 0
        self._count = 0

    def push(self, sample: float) -> None:
        """Append one sample (in N), dropping the oldest once the window is full."""
        k = self._next
        self._buffer[k] = sample
        self._buffer[k + self.window] = sample
        self._next = k + 1 if k + 1 < self.window else 0
        self._count += 1

    @property
    def current(self) -> np.ndarray:
        """The last ``window`` samples, oldest first, as a read-only view of shape (window,).

        The view's contents change with the next :meth:`push`: copy it to keep it. Before
        ``window`` samples have been pushed (see :attr:`ready`), the missing oldest entries are
        NaN.
        """
        return self._views[self._next]

    @property
    def ready(self) -> bool:
        """Whether at least ``window`` samples have been pushed since construction or reset."""
        return self._count >= self.window

    @property
    def count(self) -> int:
        """Samples pushed since construction or the last :meth:`reset`."""
        return self._count

    def reset(self) -> None:
        """Forget every sample (a new grasp starts)."""
        self._buffer.fill(np.nan)
        self._next = 0
        self._count = 0
