"""The slip guard: the tree's slip detector and aggregator on the 20 Hz load-cell stream."""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Access, Status

from ..behaviour import Behaviour
from ..slip.decision import GuardDecision
from ..slip.detector import MAX_WINDOW_SIZE
from ..slip.windows import WINDOW
from ..vocabulary.params import Key, Param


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
      and the samples seen since the grasp settled); when the grasp is lost, the reading
      falling under ``lost_fraction`` of the first one fed (a ``slip`` event with
      ``cause: grasp_lost``: a block yanked out of the fingers slips too fast for a window to
      show it, the squeeze's disappearance does); when one reading differs from one of the
      ``step_samples`` before it by more than ``step_fraction`` of the first (a ``slip``
      event with ``cause: force_step``: the step of a breakaway, when static friction gives
      way, is over before a window's vote can follow it, and so is a short slip that
      re-sticks after a few samples); or when the load-cell stream is invalid
      (a ``sensor_fault`` event, and its reason in ``sensor_fault``: a broken sensor is never
      read as "no slip"): a reading that is NaN, infinite or beyond ``max_force_n``; no new
      sample for ``max_sample_age_s`` (a dropout: the sample's time stamp stops advancing);
      the same reading, to the last bit, ``stuck_samples`` times in a row (a stuck sensor: a
      live one's noise spans several quantization steps, so this does not happen by chance);
      or when the detector's output is invalid (a ``detector_fault`` event naming the
      detector, and its reason in ``detector_fault``: a broken detector is never read as "no
      slip" either): a probability that is infinite or outside [0, 1] (-6.6, 1.5), or NaN
      once the detector has been fed a full window (``window_size`` samples since the grasp
      settled, :data:`~bt_assembly.slip.detector.MAX_WINDOW_SIZE` for a detector that
      declares none), such as weights full of NaN would give;
    - never SUCCESS: run it in a ``parallel`` beside the guarded motion, which ends the guard.

    With a detector that routes each grasp by its quiet state (an ``ensemble`` with an
    ``envelope``, :mod:`bt_assembly.slip.ensemble`), a ``grasp_envelope`` event, once per
    grasp, says which of its detectors judge it (``judging``) and the grasp's level and noise.

    What it decides from a valid sample (the lost-grasp and force-step checks, the detector and
    the aggregator) is :class:`bt_assembly.slip.decision.GuardDecision`, which the slip study
    runs offline to score the same guard.

    With ``history_s``, a guard that starts while the grasp has been settled for a while
    (beside a push that follows the pick) is not blind for its first window: it first feeds
    the detector the samples of the last ``history_s`` that the load cell gave since the
    grasp settled (``grasp_settled_at_s``, from the world's sample buffer), so a slip in its
    first second is judged on a full window. Those samples are not voted on. It is off by
    default (a detector must have been trained on windows that span the start of a push:
    the task-trained LSTMs are, on 2 s of the settled grasp before each recorded push);
    ``trees/assembly.yaml`` sets 1 s, which catches a tug's slip in the push's first second
    (README, the fault campaign).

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
        max_sample_age_s: a latest sample older than this is a dropout, in s.
        stuck_samples: this many identical readings in a row are a stuck sensor (0: never;
            a noise-free simulated load cell needs 0).
        lost_fraction: a reading under this share of the first one fed is a lost grasp (0:
            never).
        step_fraction: a change from one of the last ``step_samples`` readings beyond this
            share of the first one fed is a slip (0: never). The default, 0.22, lies above
            every step of 494 recorded gentle pushes before their first slip (largest 0.20 of
            the grip) and below the breakaways of the fast slips a tug causes.
        step_samples: how many readings back the force step is measured (1, the default:
            between consecutive readings). More catches a short slip whose fall or rise is
            spread over a few samples and which re-sticks before the vote fills, and also
            more grip changes and taps that are not slip: the README's slip section has
            the trade-off measured on every slip domain.
        noise_multiple: the lost-grasp and force-step checks also need a change beyond this
            multiple of the grasp's reading noise, measured on its first window (0, the
            default: the fractions alone; :mod:`bt_assembly.slip.decision`).
            ``trees/assembly.yaml`` sets 6: on a low grip or a noisy cell, 22 % of the grip
            is what the noise does from one sample to the next.
        history_s: how much of the stream before the guard started (since the grasp settled)
            fills the detector's first window, in s (0, the default: start with an empty
            window).

    Blackboard:
        reads ``grasp_settled`` and, when present, ``grasp_settled_at_s``; writes
        ``slip_probability`` (NaN until a full window), ``slip_flag``, ``slip_declared``,
        ``slip_evidence`` (the aggregator's progress toward a declaration, 1 at it: the vote's
        set flags over its threshold, the CUSUM's statistic over its threshold),
        ``slip_guard_active``, ``sensor_fault`` (the reason of a sensor fault, empty while
        the stream is valid) and ``detector_fault`` (the reason of a detector fault, empty
        while its output is valid).
    """

    PARAMS = (
        Param("settle_ticks", "int", "Ticks after the grasp settles before samples are fed.",
              default=2, minimum=0, maximum=200),
        Param("max_force_n", "float", "Readings beyond this magnitude are a sensor fault (N).",
              default=60.0, minimum=0.1, maximum=10_000.0),
        Param("max_sample_age_s", "float", "A latest sample older than this is a dropout (s).",
              default=0.15, minimum=0.0, maximum=60.0),
        Param("stuck_samples", "int", "Identical readings in a row that are a stuck sensor "
              "(0: never).", default=10, minimum=0, maximum=10_000),
        Param("lost_fraction", "float", "A reading under this share of the first one fed is "
              "a lost grasp (0: never).", default=0.3, minimum=0.0, maximum=1.0),
        Param("step_fraction", "float", "A change from one of the last step_samples readings "
              "beyond this share of the first one fed is a slip (0: never).", default=0.22,
              minimum=0.0, maximum=10.0),
        Param("step_samples", "int", "How many readings back the force step is measured "
              "(1: between consecutive readings).", default=1, minimum=1, maximum=WINDOW),
        Param("noise_multiple", "float", "The lost-grasp and force-step checks also need a "
              "change beyond this multiple of the grasp's reading noise (0: the fractions "
              "alone).", default=0.0, minimum=0.0, maximum=1000.0),
        Param("history_s", "float", "Seconds of the stream before the guard started (since "
              "the grasp settled) that fill the first window (0: none).", default=0.0,
              minimum=0.0, maximum=10.0),
    )
    READS = (Key("grasp_settled", "True while a settled grasp is held."),)
    WRITES = (
        Key("slip_probability", "The detector's latest slip probability (NaN: no full window)."),
        Key("slip_flag", "Whether the latest probability reached the detector's threshold."),
        Key("slip_declared", "Whether the aggregator declared slip."),
        Key("slip_evidence", "The aggregator's progress toward a declaration (1: declared; "
            "NaN for an aggregator that reports none)."),
        Key("slip_guard_active", "Whether the guard is feeding samples to the detector."),
        Key("sensor_fault", "Why the load-cell stream was found invalid; empty while valid."),
        Key("detector_fault", "Why the slip detector's output was found invalid; empty while "
            "valid."),
    )

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        # an optional read, so not in READS (the loader would require a writer): trees that
        # set grasp_settled themselves, without pick or regrip, have no settle time
        self.blackboard.register_key(key="grasp_settled_at_s", access=Access.READ)
        self._detector: Any = None
        self._decision: GuardDecision | None = None
        self._settled_ticks = 0
        self._samples = 0
        self._last_sample: tuple[float, float] | None = None
        self._repeats = 0
        self._fed = 0
        self._fill = MAX_WINDOW_SIZE
        self._history_problem: tuple[str, float] | None = None
        self._judging_recorded = False
        self._routes = False

    def initialise(self) -> None:
        self._detector = self.context.service("slip_detector")
        aggregator = (self.context.services.get("slip_aggregator")
                      or self.context.default_service("slip_aggregator"))
        self._decision = GuardDecision(self._detector, aggregator,
                                       lost_fraction=self.param("lost_fraction"),
                                       step_fraction=self.param("step_fraction"),
                                       step_samples=self.param("step_samples"),
                                       noise_multiple=self.param("noise_multiple"))
        # a detector that routes grasps (an ensemble with an envelope) says whom it chose
        self._routes = getattr(self._detector, "envelope", None) is not None
        size = getattr(self._detector, "window_size", None)
        self._fill = size if isinstance(size, int) and 1 <= size <= MAX_WINDOW_SIZE \
            else MAX_WINDOW_SIZE
        self._restart()
        self._write(math.nan, False, False, False)
        self.blackboard.set("sensor_fault", "")
        self.blackboard.set("detector_fault", "")

    def terminate(self, new_status: Status) -> None:
        """Stop watching: whatever ended the guard (its own declaration, or the guarded motion
        finishing first), it no longer feeds the detector."""
        if self._detector is not None:
            self.blackboard.set("slip_guard_active", False)

    def _restart(self) -> None:
        self._decision.reset()
        self._settled_ticks = 0
        self._samples = 0
        self._last_sample = None
        self._repeats = 0
        self._fed = 0
        self._history_problem = None
        self._judging_recorded = False

    def _feed(self, force_n: float) -> tuple[float, str | None]:
        """Feed one sample to the detector: its output, and why that output cannot be trusted
        (None while it can)."""
        probability = float(self._detector.update(force_n))
        self._fed += 1
        if self._routes and not self._judging_recorded:
            self._record_judging()
        if probability != probability:  # NaN: a window filling, until a full one was fed
            if self._fed < self._fill:
                return probability, None
            return probability, (f"returned NaN after {self._fed} samples (its window is "
                                 f"{self._fill})")
        if not 0.0 <= probability <= 1.0:
            return probability, f"returned {probability!r}, not a probability in [0, 1]"
        return probability, None

    def _record_judging(self) -> None:
        """Once a detector that routes grasps (an ensemble with an envelope) has chosen who
        judges this one, a ``grasp_envelope`` event says which, with the grasp's quiet
        state."""
        state = getattr(self._detector, "quiet_state", None)
        judging = getattr(self._detector, "judging", None)
        if state is None or judging is None:
            return
        self._judging_recorded = True
        level, noise = state
        why = getattr(self._detector, "outside_because", None)
        where = "inside the members' envelope"
        if judging != "members":
            where = "outside the members' envelope" + (f" ({why})" if why else "")
        self.context.record(self.path, "grasp_envelope",
                            f"the grasp reads {level:.2f} N with {noise:.3f} N of noise, "
                            f"{where}: judged by the {judging} detectors", judging=judging,
                            level_n=round(level, 4), noise_n=round(noise, 5),
                            outside_because=why)

    def _detector_fault(self, problem: str, probability: float) -> Status:
        """Fail safe on an invalid detector output: a ``detector_fault`` event naming the
        detector, the reason in ``detector_fault``, and FAILURE."""
        name = type(self._detector).__name__
        reason = f"detector fault: slip detector {name} {problem}"
        self.feedback_message = reason
        self.context.record(self.path, "detector_fault", reason, detector=name,
                            probability=repr(probability), samples=self._samples)
        self._write(math.nan, False, False, True)
        self.blackboard.set("detector_fault", reason)
        return Status.FAILURE

    def _sensor_problem(self, now_s: float | None, t_s: float | None,
                        force_n: float) -> str | None:
        """Why the latest sample ``(t_s, force_n)`` cannot be trusted at ``now_s``, or None.

        Without time stamps (a world with ``load_cell_n`` only) every tick is a new sample
        and there is no dropout check."""
        if not math.isfinite(force_n) or abs(force_n) > self.param("max_force_n"):
            return f"load cell reads {force_n!r} N"
        if t_s is not None:
            age = now_s - t_s
            if not age <= self.param("max_sample_age_s") + 1e-9:  # NaN: no sample yet
                return (f"no load-cell sample for {age:.2f} s (dropout)" if math.isfinite(age)
                        else "no load-cell sample yet")
        else:
            t_s = float(self._samples + self._settled_ticks)
        if self._last_sample is not None and t_s != self._last_sample[0]:
            self._repeats = self._repeats + 1 if force_n == self._last_sample[1] else 0
        self._last_sample = (t_s, force_n)
        stuck = self.param("stuck_samples")
        if stuck and self._repeats + 1 >= stuck:
            return f"load cell stuck at {force_n!r} N for {self._repeats + 1} samples"
        return None

    def _fill_from_history(self, world: Any, t_s: float | None) -> None:
        """Feed the detector the valid samples of this settled grasp from the last
        ``history_s`` before ``t_s`` (without voting on them), when the world keeps a history
        and the blackboard says when the grasp settled."""
        span = self.param("history_s")
        history = getattr(world, "load_cell_history", None)
        if not span or history is None or t_s is None \
                or not self.blackboard.exists("grasp_settled_at_s"):
            return
        try:
            settled_at = float(self.blackboard.get("grasp_settled_at_s"))
        except (TypeError, ValueError):
            return
        limit = self.param("max_force_n")
        for stamp, reading in history(max(settled_at, t_s - span)):
            if stamp < t_s and math.isfinite(reading) and abs(reading) <= limit:
                self._decision.observe(float(reading))
                probability, problem = self._feed(float(reading))
                if problem is not None:
                    self._history_problem = (problem, probability)
                    return

    def _declare(self, message: str, **data: Any) -> Status:
        """Declare slip: a ``slip`` event with ``data`` and the samples fed, and FAILURE."""
        self.feedback_message = message
        self.context.record(self.path, "slip", message, samples=self._samples, **data)
        return Status.FAILURE

    def _write(self, probability: float, flag: bool, declared: bool, active: bool) -> None:
        self.blackboard.set("slip_probability", probability)
        self.blackboard.set("slip_flag", flag)
        self.blackboard.set("slip_declared", declared)
        self.blackboard.set("slip_evidence", round(self._decision.evidence, 4))
        self.blackboard.set("slip_guard_active", active)

    def update(self) -> Status:
        world = self.context.world
        if world is None:
            raise RuntimeError("slip_guard needs a scene (the tree file has no 'scene:')")
        sample = getattr(world, "load_cell_sample", None)
        if sample is not None:
            t_s, force_n = (float(v) for v in sample())
            now_s: float | None = float(world.time_s)
        else:
            t_s, now_s, force_n = None, None, float(world.load_cell_n())
        settled = bool(self.blackboard.get("grasp_settled")) \
            if self.blackboard.exists("grasp_settled") else False
        if not settled:
            if self._samples or self._settled_ticks:
                self._restart()
            self._write(math.nan, False, False, False)
            self.feedback_message = "inactive: no settled grasp"
            return Status.RUNNING
        problem = self._sensor_problem(now_s, t_s, force_n)
        if problem is not None:
            reason = f"sensor fault: {problem}"
            self.feedback_message = reason
            self.context.record(self.path, "sensor_fault", reason, force_n=repr(force_n))
            self._write(math.nan, False, False, True)
            self.blackboard.set("sensor_fault", reason)
            return Status.FAILURE
        self._settled_ticks += 1
        if self._settled_ticks <= self.param("settle_ticks"):
            self.feedback_message = "grasp settling"
            self._write(math.nan, False, False, False)
            return Status.RUNNING
        decision = self._decision
        first = decision.reference_n is None
        cause = decision.check_force(force_n)
        if first:
            self._fill_from_history(world, t_s)
        reference = decision.reference_n
        if cause == "grasp_lost":
            message = (f"grasp lost: the load cell reads {force_n:.2f} N, under "
                       f"{self.param('lost_fraction'):g} of the {reference:.2f} N the "
                       f"guard started with")
            self._write(math.nan, False, True, True)
            return self._declare(message, cause="grasp_lost", force_n=force_n)
        if cause == "force_step":
            span = self.param("step_samples")
            within = "in one sample" if span == 1 else f"within {span} samples"
            message = (f"force step: the load cell went from {decision.step_from_n:.2f} to "
                       f"{force_n:.2f} N {within}, more than "
                       f"{self.param('step_fraction'):g} of the {reference:.2f} N the guard "
                       f"started with")
            self._write(math.nan, False, True, True)
            return self._declare(message, cause="force_step", force_n=force_n)
        if self._history_problem is not None:
            return self._detector_fault(*self._history_problem)
        probability, problem = self._feed(force_n)
        self._samples += 1
        if problem is not None:
            return self._detector_fault(problem, probability)
        declared = decision.aggregate(probability)
        flag = decision.flag
        self._write(probability, flag, declared, True)
        if declared:
            return self._declare(f"slip declared at p = {probability:.2f} after "
                                 f"{self._samples} samples of a settled grasp",
                                 cause="detector", probability=probability, force_n=force_n)
        shown = "window filling" if probability != probability else f"p = {probability:.2f}"
        self.feedback_message = f"watching: {shown}"
        return Status.RUNNING


#: The node types of this module, ``(name, node type)`` pairs.
NODE_TYPES = (("slip_guard", SlipGuard),)
