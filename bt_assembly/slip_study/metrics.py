"""Slip-detection metrics: the paper's sensitivity and specificity, and what a grasp guard needs.

- :class:`ConfusionMatrix`: counts of per-window (or per-sample) predictions against labels,
  with sensitivity ``tp / (tp + fn)`` and specificity ``tn / (tn + fp)`` as the paper defines
  them (section III-E), accuracy and precision, and Wilson score intervals for each.
- :func:`false_alarms_per_minute`: alarms raised while the grasp is stable, per minute of
  stable grasp (:func:`stable_mask`: optionally not until a slip has left the detector's
  window).
- :func:`detection_latency_s` and :func:`slip_distance_at_detection_m`: how late and how far
  into a slip the first alarm comes.

Empty denominators (no positives, no stable samples, a trace that never slipped or was never
flagged) give NaN, never an exception, so a metric over a subset stays computable; pool
matrices with ``+`` before dividing rather than averaging ratios.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..stats import wilson_interval

#: Tolerance on sample instants, in s (a flag exactly at the onset instant counts as at it).
TIME_TOLERANCE_S = 1e-9


def _ratio(numerator: int, denominator: int) -> float:
    return numerator / denominator if denominator > 0 else math.nan


def _as_bool_1d(name: str, values: np.ndarray | Sequence[bool]) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    return arr.astype(bool)


@dataclass(frozen=True)
class ConfusionMatrix:
    """Counts of binary predictions against labels (positive = slip).

    Attributes:
        tp: slip predicted and labelled.
        fp: slip predicted, not labelled.
        tn: no slip predicted, none labelled.
        fn: slip labelled, not predicted.
    """

    tp: int = 0
    fp: int = 0
    tn: int = 0
    fn: int = 0

    def __post_init__(self) -> None:
        for name in ("tp", "fp", "tn", "fn"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_predictions(cls, predictions: np.ndarray | Sequence[bool],
                         labels: np.ndarray | Sequence[bool]) -> ConfusionMatrix:
        """Count predictions against labels.

        Args:
            predictions: predicted slip flags, shape (n,), boolean or 0/1.
            labels: true slip labels (or window tags), shape (n,), boolean or 0/1.

        Returns:
            The matrix (all zeros for empty inputs).

        Raises:
            ValueError: the inputs are not 1-D or differ in length.
        """
        pred = _as_bool_1d("predictions", predictions)
        true = _as_bool_1d("labels", labels)
        if pred.shape != true.shape:
            raise ValueError(f"predictions and labels differ in length: {pred.shape[0]} "
                             f"vs {true.shape[0]}")
        tp = int(np.count_nonzero(pred & true))
        fp = int(np.count_nonzero(pred & ~true))
        fn = int(np.count_nonzero(~pred & true))
        return cls(tp=tp, fp=fp, tn=int(pred.shape[0]) - tp - fp - fn, fn=fn)

    def __add__(self, other: ConfusionMatrix) -> ConfusionMatrix:
        if not isinstance(other, ConfusionMatrix):
            return NotImplemented
        return ConfusionMatrix(self.tp + other.tp, self.fp + other.fp, self.tn + other.tn,
                               self.fn + other.fn)

    @property
    def n(self) -> int:
        """All counted items."""
        return self.tp + self.fp + self.tn + self.fn

    @property
    def positives(self) -> int:
        """Labelled slip: ``tp + fn``."""
        return self.tp + self.fn

    @property
    def negatives(self) -> int:
        """Labelled no slip: ``tn + fp``."""
        return self.tn + self.fp

    @property
    def sensitivity(self) -> float:
        """``tp / (tp + fn)`` (recall, true-positive rate); NaN without positives."""
        return _ratio(self.tp, self.positives)

    @property
    def specificity(self) -> float:
        """``tn / (tn + fp)`` (true-negative rate); NaN without negatives."""
        return _ratio(self.tn, self.negatives)

    @property
    def accuracy(self) -> float:
        """``(tp + tn) / n``; NaN when empty."""
        return _ratio(self.tp + self.tn, self.n)

    @property
    def precision(self) -> float:
        """``tp / (tp + fp)``; NaN when nothing was predicted slip."""
        return _ratio(self.tp, self.tp + self.fp)

    def interval(self, metric: str, z: float = 1.96) -> tuple[float, float]:
        """Wilson interval of one of the four ratios.

        Overlapping windows of one trace are not independent trials, so on window-level
        counts the interval is optimistic; use it on per-case counts where that matters.

        Args:
            metric: ``"sensitivity"``, ``"specificity"``, ``"accuracy"`` or ``"precision"``.
            z: the standard-normal quantile.

        Returns:
            ``(low, high)``; ``(nan, nan)`` when the metric's denominator is 0.

        Raises:
            ValueError: an unknown metric.
        """
        counts = {
            "sensitivity": (self.tp, self.positives),
            "specificity": (self.tn, self.negatives),
            "accuracy": (self.tp + self.tn, self.n),
            "precision": (self.tp, self.tp + self.fp),
        }
        if metric not in counts:
            raise ValueError(f"unknown metric {metric!r}; known: {', '.join(counts)}")
        return wilson_interval(*counts[metric], z=z)

    def as_dict(self) -> dict[str, float]:
        """Counts and ratios as a flat JSON-ready mapping (NaN stays NaN)."""
        return {"tp": self.tp, "fp": self.fp, "tn": self.tn, "fn": self.fn,
                "sensitivity": self.sensitivity, "specificity": self.specificity,
                "accuracy": self.accuracy, "precision": self.precision}


def stable_mask(labels: np.ndarray | Sequence[bool], settle_samples: int = 0) -> np.ndarray:
    """The samples of a stable grasp: no slip at the sample nor in the ``settle_samples`` before.

    A windowed detector still sees a slip for ``window - 1`` samples after it ends; with
    ``settle_samples = window - 1`` a sample is stable only when the detector's whole window
    is.

    Args:
        labels: true slip per sample, shape (n,).
        settle_samples: samples after each slip sample that are not yet stable (>= 0).

    Returns:
        Boolean array of shape (n,).

    Raises:
        ValueError: ``labels`` is not 1-D or ``settle_samples`` is negative.
    """
    slip = _as_bool_1d("labels", labels)
    if settle_samples < 0:
        raise ValueError(f"settle_samples must be >= 0, got {settle_samples}")
    if settle_samples == 0 or not slip.any():
        return ~slip
    # slip somewhere in [i - settle_samples, i]: a running count over the trailing window
    counts = np.cumsum(np.concatenate(([0], slip.astype(np.int64))))
    lower = np.maximum(np.arange(slip.size) - settle_samples, 0)
    return counts[1:] - counts[lower] == 0


def false_alarm_count(flags: np.ndarray | Sequence[bool],
                      labels: np.ndarray | Sequence[bool], settle_samples: int = 0) -> int:
    """Number of false alarms: alarms raised while the grasp is stable.

    An alarm is raised where the flag goes up (or is up at the first sample); a flag that
    stays up is one alarm (a guard reacts once). It is false when the grasp is stable there
    (:func:`stable_mask`): an alarm raised during a slip is a detection, and one that stays
    up after the slip ends is that detection still, not a new alarm.

    Args:
        flags: alarm flags per sample (an aggregator's output), shape (n,).
        labels: true slip per sample, shape (n,); False = stable grasp.
        settle_samples: see :func:`stable_mask` (0: every no-slip sample is stable).

    Returns:
        The count.

    Raises:
        ValueError: the inputs are not 1-D or differ in length.
    """
    flag = _as_bool_1d("flags", flags)
    slip = _as_bool_1d("labels", labels)
    if flag.shape != slip.shape:
        raise ValueError(f"flags and labels differ in length: {flag.shape[0]} vs {slip.shape[0]}")
    raised = flag & ~np.concatenate(([False], flag[:-1]))
    return int(np.count_nonzero(raised & stable_mask(slip, settle_samples)))


def false_alarms_per_minute(flags: np.ndarray | Sequence[bool],
                            labels: np.ndarray | Sequence[bool],
                            sample_rate_hz: float = 20.0, settle_samples: int = 0) -> float:
    """False alarms (see :func:`false_alarm_count`) per minute of stable grasp.

    Args:
        flags: alarm flags per sample, shape (n,).
        labels: true slip per sample, shape (n,).
        sample_rate_hz: rate of the samples, in Hz.
        settle_samples: see :func:`stable_mask`; the stable-grasp time is the number of
            stable samples divided by ``sample_rate_hz``.

    Returns:
        Alarms per minute; NaN when there is no stable sample.

    Raises:
        ValueError: bad shapes, or a non-positive sample rate.
    """
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be > 0, got {sample_rate_hz}")
    count = false_alarm_count(flags, labels, settle_samples)
    stable = int(np.count_nonzero(stable_mask(labels, settle_samples)))
    if stable == 0:
        return math.nan
    return count / (stable / sample_rate_hz / 60.0)


def _detection_index(flags: np.ndarray | Sequence[bool], onset_s: float,
                     t_s: np.ndarray | Sequence[float]) -> int | None:
    flag = _as_bool_1d("flags", flags)
    t = np.asarray(t_s, dtype=float)
    if t.shape != flag.shape:
        raise ValueError(f"flags and t_s differ in length: {flag.shape[0]} vs {t.shape[0]}")
    if not math.isfinite(onset_s):
        return None
    hits = np.flatnonzero(flag & (t >= onset_s - TIME_TOLERANCE_S))
    return int(hits[0]) if hits.size else None


def detection_latency_s(flags: np.ndarray | Sequence[bool], onset_s: float,
                        t_s: np.ndarray | Sequence[float]) -> float:
    """Time from a slip onset to the first flag at or after it.

    Flags before the onset are false alarms, not detections, and are ignored here.

    Args:
        flags: alarm flags per sample, shape (n,).
        onset_s: the slip onset in s (``RigTrace.slip_onset_s``); NaN for no slip.
        t_s: sample instants in s, shape (n,).

    Returns:
        ``t_s[first flag at or after onset] - onset_s``, in s (>= 0, up to the tolerance);
        NaN when the onset is NaN or no flag follows it.

    Raises:
        ValueError: the inputs differ in length.
    """
    index = _detection_index(flags, onset_s, t_s)
    if index is None:
        return math.nan
    return max(0.0, float(np.asarray(t_s, dtype=float)[index]) - onset_s)


def slip_distance_at_detection_m(flags: np.ndarray | Sequence[bool], onset_s: float,
                                 t_s: np.ndarray | Sequence[float],
                                 rel_disp_m: np.ndarray | Sequence[float]) -> float:
    """How far the block had slid relative to the pad when the slip was first flagged.

    The distance is ``|d(t_detect) - d(onset)|`` with ``d`` the relative displacement
    (``RigTrace.rel_disp_20hz_m``) and ``d(onset)`` linearly interpolated between samples, so
    the solver's creep before the onset is not counted.

    Args:
        flags: alarm flags per sample, shape (n,).
        onset_s: the slip onset in s; NaN for no slip.
        t_s: sample instants in s, shape (n,), increasing.
        rel_disp_m: relative displacement at each sample, in m, shape (n,).

    Returns:
        The distance in m; NaN when the onset is NaN or no flag follows it.

    Raises:
        ValueError: the inputs differ in length.
    """
    disp = np.asarray(rel_disp_m, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if disp.shape != t.shape:
        raise ValueError(f"rel_disp_m and t_s differ in length: {disp.shape[0]} vs {t.shape[0]}")
    index = _detection_index(flags, onset_s, t)
    if index is None:
        return math.nan
    return abs(float(disp[index]) - float(np.interp(onset_s, t, disp)))
