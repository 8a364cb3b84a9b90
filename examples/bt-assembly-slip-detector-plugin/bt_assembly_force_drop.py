"""A slip-detector plugin in one file: ``force_drop``, slip when the grip force falls off its peak.

A gentle grasp that slips loses normal force: the block's weight and the push shear it out of
the fingers, and the pads' contact relaxes. ``force_drop`` reads only that, from the same 20 Hz
normal-force stream the built-in detectors see, without training: its probability is the share
of the last ``window_size`` samples that lie more than ``drop`` below the highest force since the
grasp settled. It implements :class:`bt_assembly.protocols.StreamingSlipDetector`, which is all
the slip guard needs; subclassing the protocol gives it the guard's flag rule (probability at or
above ``threshold``; NaN, while the first window fills, never flags).

A tree chooses it like any detector::

    plugins:
      slip_detector: {name: force_drop, params: {drop: 0.2}}
"""

from __future__ import annotations

import math
from collections import deque

from bt_assembly import Param, hookimpl
from bt_assembly.protocols import StreamingSlipDetector


class ForceDropDetector(StreamingSlipDetector):
    """Slip probability: the share of the last ``window_size`` samples more than ``drop`` below
    the peak force since :meth:`reset` (the guard resets its detector when a grasp settles).

    Args:
        drop: the share of the peak force a sample must lose to count as slipping.
        window_size: samples per window (the paper's 20 at 20 Hz: one second).
        threshold: the probability at which a window is flagged.
    """

    PARAMS = (
        Param("drop", "float", "Share of the peak force a sample must lose to count as "
              "slipping.", default=0.15, minimum=0.01, maximum=0.9, blackboard=False),
        Param("window_size", "int", "Samples per window.", default=20, minimum=1, maximum=200,
              blackboard=False),
        Param("threshold", "float", "Probability at which a window is flagged.", default=0.5,
              minimum=0.01, maximum=0.99, blackboard=False),
    )

    def __init__(self, drop: float = 0.15, window_size: int = 20, threshold: float = 0.5):
        self.drop, self.window_size, self.threshold = float(drop), int(window_size), threshold
        self._window: deque[float] = deque(maxlen=self.window_size)
        self._peak = -math.inf

    def reset(self) -> None:
        """Forget the window and the peak: a new grasp starts."""
        self._window.clear()
        self._peak = -math.inf

    def update(self, force_n: float) -> float:
        """Feed one sample (N); the share of the window below the peak, NaN until it is full."""
        self._peak = max(self._peak, force_n)
        self._window.append(force_n)
        if len(self._window) < self.window_size:
            return math.nan
        floor = (1.0 - self.drop) * self._peak
        return sum(sample < floor for sample in self._window) / self.window_size


@hookimpl
def bt_assembly_register_slip_detectors(register):
    """Register ``force_drop`` (the hook bt-assembly calls for slip detectors)."""
    register("force_drop", ForceDropDetector)
