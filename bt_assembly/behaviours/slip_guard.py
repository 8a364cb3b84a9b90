"""The slip guard: the tree's slip detector and aggregator on the 20 Hz load-cell stream."""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Status

from ..behaviour import Behaviour
from ..slip.aggregators import VoteAggregator
from ..tree.params import Key, Param


class SlipGuard(Behaviour):
    """Watch the fingertip normal force for slip while a settled grasp is held.

    Every tick the guard reads the latest 20 Hz load-cell sample, and, while the grasp is
    settled (blackboard ``grasp_settled`` true, written by ``pick`` and ``regrip``), feeds it
    to the tree's slip detector (``plugins: {slip_detector: ...}``) and the detector's output
    to the tree's aggregator (``plugins: {slip_aggregator: ...}``; the paper's ``vote``, 7 of
    the last 10 flags, when the tree chooses none).

    - RUNNING while no slip is declared (also while the grasp is not settled: the guard is then
      inactive, and it resets the detector and the aggregator so that no window ever spans a
      grasp or release transient, the paper's false positives);
    - FAILURE when the aggregator declares slip (a ``slip`` event with the time, probability
      and the samples seen since the grasp settled), or when the load cell reports an invalid
      value: NaN, infinite, or beyond ``max_force_n`` (a ``sensor_fault`` event: a broken
      sensor is never read as "no slip");
    - never SUCCESS: run it in a ``parallel`` beside the guarded motion, which ends the guard.

    Put it beside the push:

    .. code-block:: yaml

        - parallel:
            policy: success_on_one
            children:
              - push: {distance_m: 0.06}
              - slip_guard: {}

    Parameters:
        settle_ticks: ticks after the grasp settled before samples are fed (lets the fingers'
            last ringing die out; the detector needs its window on top of this).
        max_force_n: readings beyond this magnitude are a sensor fault, in N.

    Blackboard:
        reads ``grasp_settled``; writes ``slip_probability`` (NaN until a full window),
        ``slip_flag``, ``slip_declared`` and ``slip_guard_active``.
    """

    PARAMS = (
        Param("settle_ticks", "int", "Ticks after the grasp settles before samples are fed.",
              default=2, minimum=0, maximum=200),
        Param("max_force_n", "float", "Readings beyond this magnitude are a sensor fault (N).",
              default=60.0, minimum=0.1, maximum=10_000.0),
    )
    READS = (Key("grasp_settled", "True while a settled grasp is held."),)
    WRITES = (
        Key("slip_probability", "The detector's latest slip probability (NaN: no full window)."),
        Key("slip_flag", "Whether the latest probability reached the detector's threshold."),
        Key("slip_declared", "Whether the aggregator declared slip."),
        Key("slip_guard_active", "Whether the guard is feeding samples to the detector."),
    )

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._detector: Any = None
        self._aggregator: Any = None
        self._settled_ticks = 0
        self._samples = 0

    def initialise(self) -> None:
        self._detector = self.context.service("slip_detector")
        self._aggregator = self.context.services.get("slip_aggregator") or VoteAggregator()
        self._restart()
        self._write(math.nan, False, False, False)

    def terminate(self, new_status: Status) -> None:
        """Stop watching: whatever ended the guard (its own declaration, or the guarded motion
        finishing first), it no longer feeds the detector."""
        if self._detector is not None:
            self.blackboard.set("slip_guard_active", False)

    def _restart(self) -> None:
        self._detector.reset()
        self._aggregator.reset()
        self._settled_ticks = 0
        self._samples = 0

    def _write(self, probability: float, flag: bool, declared: bool, active: bool) -> None:
        self.blackboard.set("slip_probability", probability)
        self.blackboard.set("slip_flag", flag)
        self.blackboard.set("slip_declared", declared)
        self.blackboard.set("slip_guard_active", active)

    def update(self) -> Status:
        world = self.context.world
        if world is None:
            raise RuntimeError("slip_guard needs a scene (the tree file has no 'scene:')")
        force_n = float(world.load_cell_n())
        settled = bool(self.blackboard.get("grasp_settled")) \
            if self.blackboard.exists("grasp_settled") else False
        if not settled:
            if self._samples or self._settled_ticks:
                self._restart()
            self._write(math.nan, False, False, False)
            self.feedback_message = "inactive: no settled grasp"
            return Status.RUNNING
        if not math.isfinite(force_n) or abs(force_n) > self.param("max_force_n"):
            reason = f"sensor fault: load cell reads {force_n!r} N"
            self.feedback_message = reason
            self.context.record(self.path, "sensor_fault", reason, force_n=repr(force_n))
            self._write(math.nan, False, False, True)
            return Status.FAILURE
        self._settled_ticks += 1
        if self._settled_ticks <= self.param("settle_ticks"):
            self.feedback_message = "grasp settling"
            self._write(math.nan, False, False, False)
            return Status.RUNNING
        probability = float(self._detector.update(force_n))
        self._samples += 1
        flag = probability == probability and probability >= self._detector.threshold
        value = probability if getattr(self._aggregator, "INPUT", "flag") == "probability" \
            else flag
        declared = bool(self._aggregator.update(value))
        self._write(probability, flag, declared, True)
        if declared:
            message = (f"slip declared at p = {probability:.2f} after {self._samples} samples "
                       f"of a settled grasp")
            self.feedback_message = message
            self.context.record(self.path, "slip", message, probability=probability,
                                force_n=force_n, samples=self._samples)
            return Status.FAILURE
        shown = "window filling" if probability != probability else f"p = {probability:.2f}"
        self.feedback_message = f"watching: {shown}"
        return Status.RUNNING
