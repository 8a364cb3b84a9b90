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

from pathlib import Path

import numpy as np

from ..tree.params import Param
from .detector import (
    WeightsError,
    WindowDetector,
    check_windows,
    read_weights,
    resolve_weights,
    write_weights,
)
from .windows import features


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
        self.factor = float(factor)
        self.threshold_n_s = threshold_n_s
        weights = resolve_weights(weights, "heuristic", ".json")
        if weights is not None:
            loaded = self.load(weights)
            self.window_size, self.factor = loaded.window_size, loaded.factor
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
        payload = read_weights(path, cls.FORMAT)
        try:
            return cls(window_size=int(payload["window_size"]), factor=float(payload["factor"]),
                       threshold_n_s=float(payload["threshold_n_s"]))
        except (KeyError, TypeError, ValueError) as error:
            raise WeightsError(f"{path}: malformed heuristic weights: {error}") from None
