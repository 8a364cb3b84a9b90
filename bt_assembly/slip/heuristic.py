"""The paper's heuristic slip detector: a threshold on the gradient of the normal force.

Section III-C: "the maximum gradient in the force was computed in a stretch of data with no
slip, and then a threshold of 3 times of that maximum gradient of the force was chosen as an
indicator of slip." Here the gradient is the first difference at 20 Hz, in N/s; a window is
slip when its own largest absolute gradient reaches the threshold

    threshold_n_s = factor * max(stable_gradient_n_s, MIN_STABLE_GRADIENT_N_S)

where ``stable_gradient_n_s`` (the *calibration*) is the largest absolute gradient of a stretch
of data with no slip and ``factor`` (the paper's 3) is the tree file's parameter: the weights
file stores the calibration, never a threshold, so ``factor`` set in a tree takes effect.

Where the calibration comes from (parameter ``calibration``):

- ``per_set`` (the default, the paper's: one threshold, computed once, used on every grasp):
  :meth:`GradientHeuristic.fit` takes the largest absolute gradient over the *clean* stretches
  of a training set, the windows none of whose samples is slip or within one window of a slip
  sample (:func:`bt_assembly.slip_study.training.windowed`'s ``near_slip``, which
  ``slip train`` and the report pass as the labels, see :attr:`GradientHeuristic.FIT_LABELS`).
  Not the windows whose rel-motion(10) *tag* is 0: a window straddling an onset holds up to 9
  slip samples and is tagged 0, and its slip gradient set the shipped /1 threshold at
  186 N/s, above every gradient a grasp makes. The calibration and where it came from are
  saved (format /2).
- ``per_grasp``: the streaming detector calibrates itself after every :meth:`reset` (the slip
  guard resets it at every settled grasp) on the first ``calibration_s`` of the grasp, assumed
  slip-free, and flags a window whose largest gradient reaches ``factor`` x that stretch's
  largest gradient. The threshold follows the grasp's own noise and grip, which a set's
  threshold cannot; a slip inside the calibration stretch raises it (and is missed).

:data:`MIN_STABLE_GRADIENT_N_S` is the floor of the calibration (both modes): a noise-free
stretch would otherwise give a zero threshold that flags every change.

``predict_proba`` maps the window's largest gradient g to ``min(1, g / (2 * threshold_n_s))``
so that the probability crosses 0.5 exactly at the threshold and detectors can share
aggregators.

Weights files: ``bt-assembly-slip-heuristic/2`` holds ``window_size``, ``threshold`` (the
probability flag, 0.5), ``stable_gradient_n_s``, ``calibration_windows`` (how many clean
windows it was taken over) and ``source`` (a sentence: which stretches). The old ``/1`` (a
``threshold_n_s`` and the ``factor`` it was fitted with) is still read: its calibration is
``threshold_n_s / factor``, and the tree's ``factor`` applies to it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..vocabulary.params import Param
from . import detector as _detector
from .detector import (
    MAX_WINDOW_SIZE,
    WeightsError,
    WindowDetector,
    check_integer,
    check_number,
    check_probability_threshold,
    check_windows,
    json_weights,
    read_weights_bytes,
    resolve_weights,
    write_weights,
)
from .windows import SAMPLE_RATE_HZ, features

#: The largest factor (threshold over the calibration) a tree file or a /1 weights file may
#: hold.
MAX_FACTOR = 1e3
#: The largest gradient (N/s) a weights file may hold, as a calibration (/2) or a threshold
#: (/1): far above any load cell's slew.
MAX_THRESHOLD_N_S = 1e9
#: The floor of the calibration, in N/s: one 5 mN step between two 20 Hz samples, the noise of
#: the quietest load cell the slip domains model (0.005 N) and the rig cell's resolution. With
#: the paper's factor 3, a noise-free stream flags a change of 15 mN between two samples.
MIN_STABLE_GRADIENT_N_S = 0.1
#: The longest per-grasp calibration stretch, in s.
MAX_CALIBRATION_S = 60.0
#: The longest ``source`` sentence a weights file may hold, in characters.
MAX_SOURCE_CHARS = 500
#: The ways the calibration is obtained (see the module docstring).
CALIBRATIONS = ("per_set", "per_grasp")

FORMAT_V1 = "bt-assembly-slip-heuristic/1"
_FIELDS_V2 = frozenset({"format", "window_size", "threshold", "stable_gradient_n_s",
                        "calibration_windows", "source"})


class GradientHeuristic(WindowDetector):
    """Gradient-threshold slip detector (the paper's Table I).

    Args:
        window_size: samples per window (a weights file's own window replaces it).
        factor: the threshold as a multiple of the calibration (the paper's 3); always this
            value, a weights file's included.
        stable_gradient_n_s: the calibration, in N/s, when known (else :meth:`fit` or the
            weights file sets it; unused in ``per_grasp`` mode).
        weights: a weights file (``shipped``: the project's calibration on the rig set's
            training split; ``shipped:task``: on the task set; None: uncalibrated).
        calibration: ``per_set`` (the calibration of the set, from ``fit`` or the weights) or
            ``per_grasp`` (each grasp's first ``calibration_s``, streaming only).
        calibration_s: the per-grasp calibration stretch, in s (20 samples at 20 Hz for the
            default 1 s: one window).
        threshold_n_s: the threshold in N/s instead of ``stable_gradient_n_s`` (the
            calibration is then ``threshold_n_s / factor``).

    Raises:
        ValueError: a factor, calibration, stretch or threshold out of range, or both
            ``stable_gradient_n_s`` and ``threshold_n_s`` given.
        WeightsError: the weights file is unreadable or malformed (:meth:`load`).
    """

    FORMAT = "bt-assembly-slip-heuristic/2"
    #: The paper's rule reads its threshold off the training data's own no-slip gradients;
    #: added noise would only raise it.
    AUGMENTED_TRAINING = False
    #: What :meth:`fit` wants as labels: ``near_slip`` (1 for a window that holds a slip
    #: sample or lies within one window of one), not the rel-motion tags
    #: (:func:`bt_assembly.slip_study.training.fit_labels`).
    FIT_LABELS = "near_slip"
    PARAMS = (
        Param("weights", "str", "Weights file (JSON) with the per-set calibration; 'shipped' "
              "(default): the project's calibration on the rig set; null: uncalibrated.",
              default="shipped", blackboard=False),
        Param("factor", "float", "Threshold as a multiple of the largest no-slip gradient "
              "(the paper's 3).", default=3.0, minimum=0.1, maximum=MAX_FACTOR,
              blackboard=False),
        Param("calibration", "str", "Where the largest no-slip gradient comes from: the "
              "weights file's set (per_set, the paper's) or each grasp's first calibration_s "
              "(per_grasp).", default="per_set", choices=CALIBRATIONS, blackboard=False),
        Param("calibration_s", "float", "Seconds at the start of each grasp, assumed "
              "slip-free, that calibrate a per_grasp threshold.", default=1.0, minimum=0.1,
              maximum=MAX_CALIBRATION_S, blackboard=False),
    )

    def __init__(self, window_size: int = 20, factor: float = 3.0,
                 stable_gradient_n_s: float | None = None, weights: str | None = None,
                 calibration: str = "per_set", calibration_s: float = 1.0,
                 threshold_n_s: float | None = None):
        super().__init__(window_size)
        if not (math.isfinite(factor) and 0 < factor <= MAX_FACTOR):
            raise ValueError(f"factor must be a finite number in (0, {MAX_FACTOR:g}], got "
                             f"{factor!r}")
        if calibration not in CALIBRATIONS:
            raise ValueError(f"calibration must be one of {', '.join(CALIBRATIONS)}, got "
                             f"{calibration!r}")
        if not (math.isfinite(calibration_s) and 0 < calibration_s <= MAX_CALIBRATION_S):
            raise ValueError(f"calibration_s must be in (0, {MAX_CALIBRATION_S:g}] s, got "
                             f"{calibration_s!r}")
        for name, value in (("stable_gradient_n_s", stable_gradient_n_s),
                            ("threshold_n_s", threshold_n_s)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if stable_gradient_n_s is not None and threshold_n_s is not None:
            raise ValueError("give stable_gradient_n_s or threshold_n_s, not both")
        self.factor = float(factor)
        self.calibration = calibration
        self.calibration_s = float(calibration_s)
        #: Samples of the per-grasp calibration stretch (at least 2: one gradient).
        self.calibration_samples = max(2, round(self.calibration_s * SAMPLE_RATE_HZ))
        self.stable_gradient_n_s = (threshold_n_s / self.factor if threshold_n_s is not None
                                    else stable_gradient_n_s)
        self.calibration_windows: int | None = None
        self.source = "given" if self.stable_gradient_n_s is not None else ""
        weights = resolve_weights(weights, "heuristic", ".json")
        if weights is not None:
            loaded = self.load(weights)
            WindowDetector.__init__(self, loaded.window_size)  # the file's window, its buffer
            self.stable_gradient_n_s = loaded.stable_gradient_n_s
            self.calibration_windows = loaded.calibration_windows
            self.source = loaded.source
        self._grasp_calibration_n_s: float | None = None
        self._reset_grasp()

    # -- the threshold ---------------------------------------------------------------------

    @property
    def threshold_n_s(self) -> float | None:
        """The gradient threshold in force, in N/s: ``factor`` x the calibration (floored at
        :data:`MIN_STABLE_GRADIENT_N_S`), the set's or, in ``per_grasp`` mode, the current
        grasp's; None while there is no calibration (unfitted, or a grasp still calibrating).
        """
        calibration = (self._grasp_calibration_n_s if self.calibration == "per_grasp"
                       else self.stable_gradient_n_s)
        if calibration is None:
            return None
        return self.factor * max(calibration, MIN_STABLE_GRADIENT_N_S)

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Calibrate on the clean windows: the largest absolute gradient of those labelled 0.

        Args:
            windows: force windows, shape (n, window_size), in N.
            labels: 1 for a window that is not a clean no-slip stretch (a slip sample in it or
                within one window of it: ``Windowed.near_slip``), 0 for a clean one. Given the
                rel-motion tags instead, the windows straddling an onset count as clean and the
                calibration takes a slip's gradient.

        Raises:
            ValueError: when no window is labelled 0.
        """
        windows = check_windows(windows, self.window_size)
        clean = np.asarray(labels) == 0
        if not clean.any():
            raise ValueError("the heuristic needs some clean no-slip windows to set its "
                             "threshold")
        gradients = np.abs(features(windows[clean], "gradient")).max(axis=1)
        self.stable_gradient_n_s = max(float(gradients.max()), MIN_STABLE_GRADIENT_N_S)
        self.calibration_windows = int(clean.sum())
        self.source = (f"the largest |gradient| of {self.calibration_windows} clean no-slip "
                       f"windows (no slip sample within one window) of {len(windows)}")

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        threshold = self.threshold_n_s
        if threshold is None:
            raise RuntimeError("the heuristic detector is not calibrated (no threshold: "
                               + ("the grasp's calibration stretch is not over)"
                                  if self.calibration == "per_grasp" else "not fitted)"))
        windows = check_windows(windows, self.window_size)
        largest = np.abs(features(windows, "gradient")).max(axis=1)
        return np.minimum(1.0, largest / (2.0 * threshold))

    # -- streaming ---------------------------------------------------------------------------

    def _reset_grasp(self) -> None:
        self._grasp_calibration_n_s = None
        self._calibration_count = 0
        self._calibration_max = 0.0
        self._previous_n = math.nan

    def reset(self) -> None:
        """Forget the streaming history (a new grasp); in ``per_grasp`` mode, calibrate
        again on the next ``calibration_s``."""
        super().reset()
        self._reset_grasp()

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample; the slip probability of the latest window.

        ``per_set``: NaN until the first window is full. ``per_grasp``: the first
        :attr:`calibration_samples` after a reset calibrate the grasp; until then NaN while
        the window fills and 0 (no slip: the stretch is assumed slip-free) once it is full.

        Raises:
            ValueError: for a NaN or infinite sample (a sensor fault, never "no slip").
        """
        if self.calibration == "per_set" or self._grasp_calibration_n_s is not None:
            return super().update(force_n)
        if not math.isfinite(force_n):
            raise ValueError(f"load-cell sample is not finite: {force_n!r}")
        if self._calibration_count:
            self._calibration_max = max(self._calibration_max,
                                        abs(force_n - self._previous_n) * SAMPLE_RATE_HZ)
        self._previous_n = force_n
        self._calibration_count += 1
        if self._calibration_count >= self.calibration_samples:
            self._grasp_calibration_n_s = self._calibration_max
            return super().update(force_n)
        self._stream.push(force_n)
        return 0.0 if self._stream.ready else math.nan

    # -- weights -----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write the calibration as a /2 weights file (the factor stays the tree's)."""
        if self.stable_gradient_n_s is None:
            raise RuntimeError("cannot save an uncalibrated heuristic detector")
        payload: dict[str, Any] = {**self.header(),
                                   "stable_gradient_n_s": self.stable_gradient_n_s,
                                   "source": self.source[:MAX_SOURCE_CHARS]}
        if self.calibration_windows is not None:
            payload["calibration_windows"] = self.calibration_windows
        write_weights(path, payload)

    @classmethod
    def load(cls, path: str | Path) -> GradientHeuristic:
        """Read weights written by :meth:`save` (/2) or by the earlier version (/1), every
        value checked before use; the detector gets the default ``factor`` and ``per_set``.

        Raises:
            WeightsError: unreadable, not this detector's JSON, a field missing, unknown (a /2
                file with a ``threshold_n_s`` or ``factor``: the threshold is the tree's
                factor x the calibration) or out of range: ``window_size`` in
                [2, :data:`MAX_WINDOW_SIZE`], ``threshold`` in (0, 1), ``stable_gradient_n_s``
                (/2) or ``threshold_n_s`` (/1) in (0, :data:`MAX_THRESHOLD_N_S`],
                ``factor`` (/1) in (0, :data:`MAX_FACTOR`], ``calibration_windows`` a count,
                ``source`` a string of at most :data:`MAX_SOURCE_CHARS` characters.
        """
        raw = read_weights_bytes(path, _detector.MAX_JSON_WEIGHTS_BYTES)
        legacy = False
        try:
            payload = json_weights(raw, path, cls.FORMAT)
        except WeightsError as error:
            try:
                payload = json_weights(raw, path, FORMAT_V1)
            except WeightsError:
                raise error from None
            legacy = True
        try:
            window_size = check_integer(payload["window_size"], "window_size", 2,
                                        MAX_WINDOW_SIZE)
            if "threshold" in payload:
                check_probability_threshold(payload["threshold"])
            if legacy:
                factor = check_number(payload["factor"], "factor", 0.0, MAX_FACTOR,
                                      open_low=True)
                threshold_n_s = check_number(payload["threshold_n_s"], "threshold_n_s", 0.0,
                                             MAX_THRESHOLD_N_S, open_low=True)
                detector = cls(window_size=window_size,
                               stable_gradient_n_s=threshold_n_s / factor)
                detector.source = (f"{FORMAT_V1}: threshold {threshold_n_s:g} N/s / factor "
                                   f"{factor:g}")
                return detector
            unknown = sorted(set(payload) - _FIELDS_V2)
            if unknown:
                raise ValueError(f"unknown field {unknown[0]!r} (a /2 file holds the "
                                 f"calibration stable_gradient_n_s; the threshold is the "
                                 f"tree's factor x it)")
            stable = check_number(payload["stable_gradient_n_s"], "stable_gradient_n_s", 0.0,
                                  MAX_THRESHOLD_N_S, open_low=True)
            count = None
            if "calibration_windows" in payload:
                count = check_integer(payload["calibration_windows"], "calibration_windows", 1,
                                      2 ** 62)
            source = payload.get("source", "")
            if not isinstance(source, str) or len(source) > MAX_SOURCE_CHARS:
                raise ValueError(f"source must be a string of at most {MAX_SOURCE_CHARS} "
                                 f"characters")
        except KeyError as error:
            raise WeightsError(f"{path}: malformed heuristic weights: missing {error}") from None
        except (TypeError, ValueError) as error:
            raise WeightsError(f"{path}: malformed heuristic weights: {error}") from None
        detector = cls(window_size=window_size, stable_gradient_n_s=stable)
        detector.calibration_windows = count
        detector.source = source
        return detector
