"""The slip guard's decision on the 20 Hz stream, apart from the tree: detector, aggregator and
the guard's two direct checks, in one object that the guard and the slip study both run.

The ``slip_guard`` behaviour (:mod:`bt_assembly.behaviours.slip_guard`) adds what only a tree
has (the blackboard, settle ticks, sensor and detector faults, the history fill); what it
decides from a valid sample is :meth:`GuardDecision.update`. Scoring a guard offline
(:mod:`bt_assembly.slip_study.events`) runs the same object, so a score is the guard's, not an
approximation of it.

Per sample, in this order (the first that holds declares slip):

1. ``lost``: the reading is under ``lost_fraction`` of the first one fed since :meth:`reset`
   (the squeeze has gone: a block yanked out of the fingers);
2. ``step``: the reading differs from one of the ``step_samples`` before it by more than
   ``step_fraction`` of the first one (a breakaway's step, over before a window's vote can
   follow it; with ``step_samples`` above 1 also a short slip's fall or rise spread over a
   few samples, which re-sticks before the vote fills);
3. ``detector``: the detector's output (its flag, or its probability for an aggregator whose
   ``INPUT`` is ``probability``) makes the aggregator declare slip.

A fraction of 0 switches its check off (the paper's guard has neither).

The fractions scale with the grip, not with the load cell's noise: on a 0.3 N grip read with
0.03 N of noise, 22 % of the grip is what the noise does from one sample to the next. With a
``noise_multiple`` the checks also need the change (the step, or the fall under the first
reading) to exceed that multiple of the grasp's reading noise, measured on its first
:data:`~bt_assembly.slip.windows.WINDOW` readings (:func:`~bt_assembly.slip.envelope.
quiet_state`; the fractions alone before). A change of 6 times the noise of one reading is
4.2 standard deviations of the difference of two: a quiet grasp with Gaussian noise makes
one about every half hour at 20 Hz.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from ..protocols import PROBABILITY, aggregator_input, slip_flag
from .envelope import quiet_state
from .windows import WINDOW

#: Why :class:`GuardDecision` declared slip (:attr:`GuardDecision.cause`).
CAUSES = ("grasp_lost", "force_step", "detector")


class GuardDecision:
    """Detector, aggregator and the guard's lost-grasp and force-step checks on one stream.

    Args:
        detector: a :class:`bt_assembly.protocols.StreamingSlipDetector`.
        aggregator: a :class:`bt_assembly.protocols.SlipAggregator`.
        lost_fraction: a reading under this share of the first one fed is a lost grasp (0:
            never).
        step_fraction: a change beyond this share of the first reading fed, from one of the
            ``step_samples`` readings before, is a slip (0: never).
        step_samples: how many readings back a step is measured (1: between consecutive
            readings).
        noise_multiple: the checks also need a change beyond this multiple of the grasp's
            reading noise (0: the fractions alone).

    Attributes:
        reference_n: the first reading fed since :meth:`reset` (None before it).
        step_from_n: the reading the latest force step was measured from (None when the
            latest check found no step).
        noise_n: the grasp's reading noise, once its first window is seen (None before; always
            None without a ``noise_multiple``).
        probability: the detector's latest output (NaN while its window fills, or when a
            direct check declared before the detector was fed).
        flag: whether that output is flagged.
        cause: why the latest :meth:`update` declared slip (one of :data:`CAUSES`), else None.
    """

    def __init__(self, detector: Any, aggregator: Any, *, lost_fraction: float = 0.0,
                 step_fraction: float = 0.0, noise_multiple: float = 0.0,
                 step_samples: int = 1):
        for name, value in (("lost_fraction", lost_fraction), ("step_fraction", step_fraction),
                            ("noise_multiple", noise_multiple)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if isinstance(step_samples, bool) or not isinstance(step_samples, int) \
                or not 1 <= step_samples <= WINDOW:
            raise ValueError(f"step_samples must be an integer in [1, {WINDOW}], got "
                             f"{step_samples!r}")
        self.detector = detector
        self.aggregator = aggregator
        self.lost_fraction = float(lost_fraction)
        self.step_fraction = float(step_fraction)
        self.noise_multiple = float(noise_multiple)
        self.step_samples = step_samples
        self.noise_n: float | None = None
        self._quiet: list[float] = []
        self._feeds_probability = aggregator_input(aggregator) == PROBABILITY
        self.reference_n: float | None = None
        self.step_from_n: float | None = None
        self._recent: deque[float] = deque(maxlen=step_samples)
        self.probability = math.nan
        self.flag = False
        self.cause: str | None = None

    def reset(self) -> None:
        """Forget the stream (a new settled grasp): the detector, the aggregator, the checks."""
        self.detector.reset()
        self.aggregator.reset()
        self.reference_n = None
        self.step_from_n = None
        self._recent.clear()
        self.noise_n = None
        self._quiet = []
        self.probability = math.nan
        self.flag = False
        self.cause = None

    @property
    def evidence(self) -> float:
        """The aggregator's progress toward a declaration (its ``evidence``; NaN for one that
        reports none)."""
        value = getattr(self.aggregator, "evidence", math.nan)
        try:
            return float(value)
        except (TypeError, ValueError):
            return math.nan

    def observe(self, force_n: float) -> None:
        """Count a reading of the settled grasp towards its noise (:attr:`noise_n`) without
        checking it: what the guard fills its first window with from before it started.
        :meth:`check_force` counts every reading it checks the same way."""
        if self.noise_multiple > 0 and self.noise_n is None:
            self._quiet.append(float(force_n))
            if len(self._quiet) >= WINDOW:
                self.noise_n = quiet_state(self._quiet)[1]
                self._quiet = []

    def check_force(self, force_n: float) -> str | None:
        """The direct checks on one reading: ``grasp_lost``, ``force_step`` or None.

        The first reading since :meth:`reset` becomes :attr:`reference_n`."""
        if self.reference_n is None:
            self.reference_n = force_n
        self.observe(force_n)
        floor = self.noise_multiple * (self.noise_n or 0.0)
        if force_n < self.lost_fraction * self.reference_n \
                and self.reference_n - force_n > floor:
            return "grasp_lost"
        step = self.step_fraction * self.reference_n
        recent, self.step_from_n = self._recent, None
        if step > 0 and recent:
            # the reading of the last few farthest from this one: a step spread over samples
            farthest = max(recent, key=lambda before: abs(force_n - before))
            if abs(force_n - farthest) > max(step, floor):
                self.step_from_n = farthest
        recent.append(force_n)
        return "force_step" if self.step_from_n is not None else None

    def aggregate(self, probability: float) -> bool:
        """Feed the aggregator one detector output; whether it declares slip."""
        self.probability = probability
        self.flag = slip_flag(self.detector, probability)
        return bool(self.aggregator.update(probability if self._feeds_probability
                                           else self.flag))

    def update(self, force_n: float) -> bool:
        """Judge one valid reading: whether slip is declared now (why in :attr:`cause`)."""
        self.cause = self.check_force(force_n)
        if self.cause is not None:
            self.probability, self.flag = math.nan, False
            return True
        declared = self.aggregate(float(self.detector.update(force_n)))
        self.cause = "detector" if declared else None
        return declared
