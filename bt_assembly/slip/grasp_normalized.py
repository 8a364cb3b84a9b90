"""Per-grasp normalization: the force in units of the grasp's own quiet second, so that one
detector reads a 0.5 N grip and a 10 N grip, a quiet load cell and a noisy one, alike.

A detector trained on one gripper learns its scales: its grip, its noise floor, how far a slip
moves its reading. On another gripper those are different and the detector fails (the slip
issue's outside measurement: a third of the slips caught). What does not change is the
relation between a slip and the grasp's own quiet state. :class:`GraspNormalizer` calibrates on
the first ``calibration`` samples after each reset of the detector (a guard resets it at every
settled grasp, so they are a quiet hold) and maps every later reading ``f`` to

    ``z = (f - f0) / s``,  ``s = max(noise, level_fraction * |f0|, floor_n)``

with ``f0`` the calibration's median, ``noise`` a robust standard deviation of its
sample-to-sample changes (1.4826 x their median absolute deviation, over sqrt(2): the noise of
one reading), ``level_fraction`` and ``floor_n`` floors that keep a noise-free simulated load
cell from dividing by zero and a barely-noisy one from blowing its quantization up to slip
size. ``scale="level"`` divides by ``max(|f0|, floor_n)`` instead (relative change).

A window detector with a ``grasp_normalizer``
(:attr:`bt_assembly.slip.detector.WindowDetector.grasp_normalizer`; a neural detector's weights
file carries it) streams the normalized force: its calibration samples also fill its first
window, so it is blind for exactly one window after a reset, like the detector without it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: The normalization scales: the grasp's noise (with floors), or its level.
SCALES = ("noise", "level")
#: Default calibration length, samples (1 s at 20 Hz: one window).
CALIBRATION_SAMPLES = 20
#: The fields of a normalization (:meth:`GraspNormalizer.as_dict`, a weights file's
#: ``grasp_normalization``).
NORMALIZATION_FIELDS = ("calibration", "scale", "level_fraction", "floor_n")
#: Default floors of the scale: a share of the grip level, and an absolute one, N.
LEVEL_FRACTION = 0.005
FLOOR_N = 0.003


def reading_noise(quiet_n: np.ndarray) -> float:
    """The noise of one reading in a quiet stretch: 1.4826 x the median absolute deviation of
    the sample-to-sample changes, over sqrt(2) (robust to a spike, unmoved by a slow drift)."""
    steps = np.diff(np.asarray(quiet_n, dtype=float))
    return 1.4826 * float(np.median(np.abs(steps - np.median(steps)))) / math.sqrt(2.0)


class GraspNormalizer:
    """The per-grasp scale of a stream (see the module docstring).

    Args:
        calibration: samples of the quiet grasp that set ``f0`` and ``s`` (>= 3).
        scale: ``"noise"`` or ``"level"``.
        level_fraction: floor of the noise scale as a share of ``|f0|``.
        floor_n: absolute floor of the scale, N (> 0).
    """

    def __init__(self, calibration: int = CALIBRATION_SAMPLES, scale: str = "noise",
                 level_fraction: float = LEVEL_FRACTION, floor_n: float = FLOOR_N):
        if not isinstance(calibration, int) or not 3 <= calibration <= 1000:
            raise ValueError(f"calibration must be an integer in [3, 1000], got {calibration!r}")
        if scale not in SCALES:
            raise ValueError(f"unknown scale {scale!r}; known: {', '.join(SCALES)}")
        if not (math.isfinite(level_fraction) and level_fraction >= 0):
            raise ValueError(f"level_fraction must be a finite number >= 0, got "
                             f"{level_fraction!r}")
        if not (math.isfinite(floor_n) and floor_n > 0):
            raise ValueError(f"floor_n must be a finite number > 0, got {floor_n!r}")
        self.calibration = calibration
        self.scale = scale
        self.level_fraction = float(level_fraction)
        self.floor_n = float(floor_n)

    def fit(self, quiet_n: np.ndarray) -> tuple[float, float]:
        """``(f0, s)`` of a quiet stretch of readings."""
        quiet = np.asarray(quiet_n, dtype=float)
        level = float(np.median(quiet))
        if self.scale == "level":
            return level, max(abs(level), self.floor_n)
        return level, max(reading_noise(quiet), self.level_fraction * abs(level), self.floor_n)

    def normalize(self, force_n: np.ndarray) -> np.ndarray:
        """A whole grasp's stream (from its first settled sample) normalized as the streaming
        detector does it: NaN for none, calibrated on its first ``calibration`` samples
        (the whole stream if shorter)."""
        force = np.asarray(force_n, dtype=float)
        if force.shape[0] == 0:
            return force.copy()
        level, scale = self.fit(force[:self.calibration])
        return (force - level) / scale

    def as_dict(self) -> dict[str, Any]:
        """The fields of :data:`NORMALIZATION_FIELDS` (the constructor's arguments)."""
        return {"calibration": self.calibration, "scale": self.scale,
                "level_fraction": self.level_fraction, "floor_n": self.floor_n}
