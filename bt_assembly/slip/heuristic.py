"""The paper's heuristic slip detector: a threshold on the gradient of the normal force.

Section III-C: "the maximum gradient in the force was computed in a stretch of data with no
slip, and then a threshold of 3 times of that maximum gradient of the force was chosen as an
indicator of slip." Here ``fit`` finds the largest absolute gradient (N/s, first difference at
20 Hz) over the windows labelled no-slip and sets the threshold to ``factor`` times it; a
window is slip when its own largest absolute gradient exceeds the threshold.

``predict_proba`` maps the window's largest gradient g to ``min(1, g / (2 * threshold))`` so
that the probability crosses 0.5 exactly at the threshold and detectors can share aggregators.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..vocabulary.params import Param
from .detector import (
    MAX_WINDOW_SIZE,
    WeightsError,
    WindowDetector,
    check_integer,
    check_number,
    check_probability_threshold,
    check_windows,
    read_weights,
    resolve_weights,
    write_weights,
)
from .windows import features

#: The largest factor (threshold over the largest no-slip gradient) a weights file may hold.
MAX_FACTOR = 1e3
#: The largest gradient threshold (N/s) a weights file may hold: far above any load cell's
#: slew (the shipped ones are 186 and 631 N/s).
MAX_THRESHOLD_N_S = 1e9


class GradientHeuristic(WindowDetector):
    """Gradient-threshold slip detector (the paper's Table I).

    Args:
        window_size: samples per window.
        factor: the threshold as a multiple of the largest no-slip gradient (the paper's 3).
        threshold_n_s: the gradient threshold in N/s, when known (else set by :meth:`fit`).
    """

    FORMAT = "bt-assembly-slip-heuristic/1"
    #: The paper's rule reads its threshold off the training data's own no-slip gradients;
    #: added noise would only raise it.
    AUGMENTED_TRAINING = False
    PARAMS = (
        Param("weights", "str", "Weights file (JSON) to load; 'shipped' (default): the "
              "project's calibration on the rig set; null: uncalibrated.", default="shipped",
              blackboard=False),
        Param("factor", "float", "Threshold as a multiple of the largest no-slip gradient.",
              default=3.0, minimum=0.1, blackboard=False),
    )

    def __init__(self, window_size: int = 20, factor: float = 3.0,
                 threshold_n_s: float | None = None, weights: str | None = None):
        super().__init__(window_size)
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"factor must be a finite number > 0, got {factor!r}")
        if threshold_n_s is not None and not (math.isfinite(threshold_n_s) and threshold_n_s > 0):
            raise ValueError(f"threshold_n_s must be a finite number > 0, got {threshold_n_s!r}")
        self.factor = float(factor)
        self.threshold_n_s = threshold_n_s
        weights = resolve_weights(weights, "heuristic", ".json")
        if weights is not None:
            loaded = self.load(weights)
            WindowDetector.__init__(self, loaded.window_size)  # the file's window, its buffer
            self.factor = loaded.factor
            self.threshold_n_s = loaded.threshold_n_s

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Set the threshold from the windows labelled 0 (no slip).

        Raises:
            ValueError: when no window is labelled no-slip.
        """
        windows = check_windows(windows, self.window_size)
        stable = np.asarray(labels) == 0
        if not stable.any():
            raise ValueError("the heuristic needs some no-slip windows to set its threshold")
        gradients = np.abs(features(windows[stable], "gradient")).max(axis=1)
        self.threshold_n_s = self.factor * float(max(gradients.max(), 1e-9))

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        if self.threshold_n_s is None:
            raise RuntimeError("the heuristic detector is not fitted (no threshold)")
        windows = check_windows(windows, self.window_size)
        largest = np.abs(features(windows, "gradient")).max(axis=1)
        return np.minimum(1.0, largest / (2.0 * self.threshold_n_s))

    def save(self, path: str | Path) -> None:
        if self.threshold_n_s is None:
            raise RuntimeError("cannot save an unfitted heuristic detector")
        write_weights(path, {**self.header(), "factor": self.factor,
                             "threshold_n_s": self.threshold_n_s})

    @classmethod
    def load(cls, path: str | Path) -> GradientHeuristic:
        """Read weights written by :meth:`save`, every value checked before use.

        Raises:
            WeightsError: unreadable, not this detector's JSON, a field missing, or out of
                range: ``window_size`` in [2, :data:`MAX_WINDOW_SIZE`], ``threshold`` in (0, 1),
                ``factor`` in (0, :data:`MAX_FACTOR`], ``threshold_n_s`` in
                (0, :data:`MAX_THRESHOLD_N_S`] (a NaN or negative threshold would never flag).
        """
        payload = read_weights(path, cls.FORMAT)
        try:
            window_size = check_integer(payload["window_size"], "window_size", 2,
                                        MAX_WINDOW_SIZE)
            if "threshold" in payload:
                check_probability_threshold(payload["threshold"])
            factor = check_number(payload["factor"], "factor", 0.0, MAX_FACTOR, open_low=True)
            threshold_n_s = check_number(payload["threshold_n_s"], "threshold_n_s", 0.0,
                                         MAX_THRESHOLD_N_S, open_low=True)
        except KeyError as error:
            raise WeightsError(f"{path}: malformed heuristic weights: missing {error}") from None
        except (TypeError, ValueError) as error:
            raise WeightsError(f"{path}: malformed heuristic weights: {error}") from None
        return cls(window_size=window_size, factor=factor, threshold_n_s=threshold_n_s)
