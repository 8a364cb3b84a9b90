"""An ensemble slip detector: several detectors read the same stream and their probabilities
are combined (plugin ``ensemble``).

Detectors trained on different inputs miss different slips. On the task's validation pushes
(``bench/guard_replay.py``) the paper's LSTM on the raw force misses slips that begin after the
grip level has shifted (a window of the new level looks like no window it was trained on),
while the same network on the force gradient, blind to the level, catches those and misses
others; the mean of their probabilities, with a 6-of-10 vote and the guard's force-step
check, misses none of the 298 pushes there.

In a tree file the members are plugin choices, validated like any other (names, parameters,
with the file and line of a mistake):

.. code-block:: yaml

    plugins:
      slip_detector:
        name: ensemble
        params:
          members:
            - {name: lstm, params: {weights: "shipped:task"}}
            - {name: lstm, params: {weights: "shipped:task_gradient"}}
          combine: mean

The runner builds the members from the registry and hands the instances to
:class:`EnsembleDetector`; in Python, pass detector objects directly. An ensemble is a
:class:`~bt_assembly.protocols.StreamingSlipDetector` (with ``predict_proba`` for batch
evaluation), not a :class:`~bt_assembly.protocols.TrainableSlipDetector`: its members are
trained, each with ``bt-assembly slip train``, so it has no ``fit``, ``save`` or ``load``
(``slip train --detector ensemble`` says to train the members).

**Specialists and the rest** (``envelope`` and ``elsewhere``). Members trained on one gripper
(the task-trained pair above) judge that gripper's grasps and miss most slips of another
one. Given an ``envelope`` (:mod:`bt_assembly.slip.envelope`: the grip level and load-cell
noise of the grasps the members were trained on, measured with ``bt-assembly slip envelope
DATA``), the ensemble reads each grasp's first window, and the members judge the grasp when
its quiet state lies in the envelope, the ``elsewhere`` members (detectors trained across
domains) when it does not. The choice holds until the next reset (a new grasp):

.. code-block:: yaml

          combine: mean
          envelope: {level_n: [3.582, 17.1875], noise_n: [0.0084, 0.2883], resolution_n: 0.005}
          elsewhere:
            - {name: lstm, params: {weights: shipped}}
            - {name: cnn, params: {weights: "shipped:zoo"}}

**A second opinion inside the envelope** (``second_opinion``). An envelope cannot tell every
other gripper from the members' own: another gripper's grasp that reads like theirs is
judged by specialists that miss many of its slips (on the slip domains' grasps that land
inside the task pair's level-and-noise box, the pair declared 31-98 % of the slips, the
cross-domain CNN, held out of the domain, 55-100 %; the load cell's grid, ``resolution_n``,
sends only another cell's grasps away). With ``second_opinion: P``, the elsewhere
members also judge the grasps inside the envelope, beside the members, and a window is
flagged when the members flag it *or* the elsewhere members' probability reaches ``P``, a
threshold stricter than their own, so that they speak up on a slip they are sure of and stay
quiet on the specialists' gripper, whose grasps they know less well. The ensemble's
probability inside the envelope is then the larger of the members' and the elsewhere
members' mapped so that ``P`` falls on :attr:`threshold` (piecewise linear, monotone): the
tree's aggregator sees one flag per window, as before.

It is a trade, measured (README, "Slip detection across domains"): on those foreign grasps, a
second opinion at 0.8 raised the rig's slips declared from 54 to 92 % and the bursts' from 71
to 88 % (``bench/slip_routed_guard.py``); on the task's own pushes (``trees/assembly.yaml``
with ``second_opinion: 0.8``, seeds 0-50) the CNN declared before the slip began in 27 of 51
episodes (all 51 succeeded; median latency 0.375 s against 0.625 s), at 0.9 in 4 of the first 17.
The shipped tree does not use it: its acceptance allows one false declaration in 100 episodes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..protocols import StreamingSlipDetector
from ..vocabulary.params import REQUIRED, Param
from .detector import MAX_WINDOW_SIZE
from .envelope import GraspEnvelope, quiet_state

COMBINERS = ("mean", "max")
#: Which group judges the current grasp (:attr:`EnsembleDetector.judging`).
GROUPS = ("members", "elsewhere")
#: How a message names one detector of each group.
_LABELS = {"members": "member", "elsewhere": "elsewhere member"}


class EnsembleDetector(StreamingSlipDetector):
    """Slip probability as the mean (or the max) of its members' probabilities.

    Streaming: every sample goes to every member (of the group judging the grasp); the
    probability is NaN until each has a full window. A window is flagged at ``threshold``, as
    for any detector, and the tree's aggregator decides on the flags.

    With an ``envelope``, the first :attr:`window_size` samples after a reset go to both
    groups, and their quiet state (:func:`~bt_assembly.slip.envelope.quiet_state`) picks the
    group that judges the grasp (:attr:`judging`): the members inside the envelope, the
    ``elsewhere`` members outside it. Only that group is fed from then on. On windows
    (:meth:`predict_proba`) each window is routed by its own quiet state, as a stream's first
    window is.

    Args:
        members: the detectors (objects with ``reset``, ``update`` and ``predict_proba``).
        combine: ``mean`` (the default: a member must be joined by evidence from the others)
            or ``max`` (any member's confidence is enough: fewer misses, more false alarms).
        threshold: probability at or above which a window is flagged.
        envelope: None, or the grasps the members judge (a
            :class:`~bt_assembly.slip.envelope.GraspEnvelope` or its mapping).
        elsewhere: the detectors that judge grasps outside the envelope (combined the same
            way); given exactly when ``envelope`` is.
        elsewhere_threshold: the flag threshold while the elsewhere members judge (None:
            the mean of their own ``threshold``, a weights file's calibrated one).
        second_opinion: None, or the threshold at which the elsewhere members' probability
            also flags a window inside the envelope (see the module docstring); needs an
            envelope.

    Raises:
        ValueError: no members, a member without the streaming methods, an unknown
            ``combine``, a malformed envelope, or an envelope without ``elsewhere`` members
            (or those without an envelope).
    """

    #: The parameters that hold nested plugin choices of the same kind: the loader validates
    #: them as choices and the runner passes built instances.
    MEMBERS = GROUPS

    PARAMS = (
        Param("members", "list", "The member detectors: plugin choices (a name, or {name, "
              "params}) of slip detectors other than ensembles.", default=REQUIRED,
              blackboard=False),
        Param("combine", "str", "How the members' probabilities combine.", default="mean",
              choices=COMBINERS, blackboard=False),
        Param("threshold", "float", "Probability at which a window is flagged.", default=0.5,
              minimum=0.01, maximum=0.99, blackboard=False),
        Param("envelope", "dict", "The grasps the members judge: {level_n: [low, high], "
              "noise_n: [low, high]} of a grasp's first window (bt-assembly slip envelope); "
              "null: every grasp.", default=None, blackboard=False),
        Param("elsewhere", "list", "The detectors that judge the grasps outside the envelope "
              "(plugin choices, as members).", default=[], blackboard=False),
        Param("elsewhere_threshold", "float", "Probability at which a window judged by the "
              "elsewhere members is flagged; absent: the mean of their own thresholds.",
              default=None, minimum=0.01, maximum=0.99, blackboard=False),
        Param("second_opinion", "float", "Inside the envelope, the elsewhere members also "
              "flag a window when their probability reaches this (stricter) threshold; "
              "absent: the members alone.", default=None, minimum=0.01, maximum=0.99,
              blackboard=False),
    )

    def __init__(self, members: list[Any], combine: str = "mean", threshold: float = 0.5,
                 envelope: GraspEnvelope | dict[str, Any] | None = None,
                 elsewhere: list[Any] | None = None, elsewhere_threshold: float | None = None,
                 second_opinion: float | None = None):
        if not members:
            raise ValueError("an ensemble needs at least one member detector")
        elsewhere = list(elsewhere or [])
        for group, detectors in zip(GROUPS, (members, elsewhere), strict=True):
            for index, member in enumerate(detectors):
                missing = [m for m in ("reset", "update", "predict_proba")
                           if not callable(getattr(member, m, None))]
                if missing:
                    raise ValueError(f"ensemble {_LABELS[group]} {index} ({member!r}) lacks "
                                     f"{', '.join(missing)}")
        if combine not in COMBINERS:
            raise ValueError(f"combine must be one of {', '.join(COMBINERS)}, got {combine!r}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold}")
        problems = self.check({"envelope": envelope, "elsewhere": elsewhere,
                               "second_opinion": second_opinion})
        if problems:
            raise ValueError(problems[0])
        if envelope is not None and not isinstance(envelope, GraspEnvelope):
            envelope = GraspEnvelope.from_mapping(envelope)
        if elsewhere and elsewhere_threshold is None:
            elsewhere_threshold = float(np.mean([getattr(m, "threshold", 0.5)
                                                 for m in elsewhere]))
        if elsewhere_threshold is not None and not 0.0 < elsewhere_threshold < 1.0:
            raise ValueError(f"elsewhere_threshold must be in (0, 1), got "
                             f"{elsewhere_threshold}")
        self.members = list(members)
        self.elsewhere = elsewhere
        self.envelope: GraspEnvelope | None = envelope
        self.combine = combine
        self.threshold = float(threshold)
        self.elsewhere_threshold = elsewhere_threshold
        if second_opinion is not None and not 0.0 < second_opinion < 1.0:
            raise ValueError(f"second_opinion must be in (0, 1), got {second_opinion}")
        self.second_opinion = None if second_opinion is None else float(second_opinion)
        #: The group judging the current grasp (one of :data:`GROUPS`); None while the first
        #: window of a grasp with an envelope fills.
        self.judging: str | None = None if envelope is not None else "members"
        self.quiet_state: tuple[float, float] | None = None
        #: Why the current grasp is outside the envelope (a phrase), None inside it or
        #: before its first window is full.
        self.outside_because: str | None = None
        self._first: list[float] = []
        # each group's latest outputs while streaming, one buffer per group (no array made
        # per sample; made on a group's first sample, again when its list is replaced)
        self._latest: dict[str, np.ndarray] = {}

    @property
    def _groups(self) -> dict[str, list[Any]]:
        """Each group's detectors, read from :attr:`members` and :attr:`elsewhere` (so that
        replacing either list, as a benchmark swapping in another detector does, takes
        effect)."""
        return {"members": self.members, "elsewhere": self.elsewhere}

    @classmethod
    def check(cls, params: dict[str, Any]) -> list[str]:
        """Problems with a tree file's ensemble parameters that its members' own checks do
        not find (``bt-assembly validate``): a malformed envelope, or an envelope without
        elsewhere members (or those without one).

        Returns:
            One-line problems; empty when they fit together.
        """
        envelope, elsewhere = params.get("envelope"), params.get("elsewhere") or []
        if (envelope is None) != (not elsewhere):
            return ["an ensemble's envelope and its elsewhere members come together: the "
                    "members judge the grasps inside it, the elsewhere members the others"]
        if params.get("second_opinion") is not None and envelope is None:
            return ["an ensemble's second_opinion is the elsewhere members' inside the "
                    "envelope: it needs an envelope and elsewhere members"]
        if envelope is not None and not isinstance(envelope, GraspEnvelope):
            try:
                GraspEnvelope.from_mapping(envelope)
            except ValueError as error:
                return [str(error)]
        return []

    def reset(self) -> None:
        """Forget the streaming history of every member (a new grasp)."""
        for member in (*self.members, *self.elsewhere):
            member.reset()
        self._first = []
        self.quiet_state = None
        self.outside_because = None
        self.judging = None if self.envelope is not None else "members"

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample to the members judging the grasp; the combined probability
        (NaN until every such member has a full window).

        Raises:
            ValueError: for a NaN or infinite sample (from the members).
        """
        if self.judging is None:
            return self._calibrating(force_n)
        if self.judging == "members" and self.second_opinion is not None:
            return self._with_second_opinion(*(self._stream(g, force_n) for g in GROUPS))
        return self._stream(self.judging, force_n)

    def _stream(self, group: str, force_n: float) -> float:
        detectors = self._groups[group]
        latest = self._latest.get(group)
        if latest is None or latest.shape[0] != len(detectors):
            latest = self._latest[group] = np.empty(len(detectors))
        for index, member in enumerate(detectors):
            latest[index] = member.update(force_n)
        self._check(latest, group)
        if np.isnan(latest).any():
            return math.nan
        return float(self._combined(latest, axis=0))

    def _calibrating(self, force_n: float) -> float:
        """Feed both groups while the grasp's first window fills; then pick the judging one."""
        outputs = [self._stream(group, force_n) for group in GROUPS]
        self._first.append(float(force_n))
        if len(self._first) < self.window_size:
            return math.nan
        assert self.envelope is not None
        self.quiet_state = quiet_state(self._first)
        self.outside_because = self.envelope.why_outside(self._first, self.quiet_state)
        inside = self.outside_because is None
        self.judging = GROUPS[0] if inside else GROUPS[1]
        self._first = []
        if not inside:
            return outputs[1]
        return outputs[0] if self.second_opinion is None \
            else self._with_second_opinion(*outputs)

    def _with_second_opinion(self, members: Any, elsewhere: Any) -> Any:
        """Inside the envelope: the larger of the members' probability and the elsewhere
        members', mapped piecewise linearly so that :attr:`second_opinion` falls on
        :attr:`threshold` (scalars while streaming, arrays of windows in batch)."""
        assert self.second_opinion is not None
        t, s, p = self.threshold, self.second_opinion, np.asarray(elsewhere)
        mapped = np.where(p <= s, p * (t / s), t + (p - s) * ((1.0 - t) / (1.0 - s)))
        out = np.maximum(members, mapped)  # NaN (a window filling) stays NaN
        return float(out) if np.ndim(out) == 0 else out

    @property
    def window_size(self) -> int:
        """Samples after which every member has a full window (the largest member window, of
        both groups; :data:`~bt_assembly.slip.detector.MAX_WINDOW_SIZE` for a member that
        declares none): the ensemble's output is NaN before, and must not be after."""
        sizes = [getattr(m, "window_size", MAX_WINDOW_SIZE)
                 for m in (*self.members, *self.elsewhere)]
        return max(s if isinstance(s, int) and 1 <= s <= MAX_WINDOW_SIZE else MAX_WINDOW_SIZE
                   for s in sizes)

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        """Combined probabilities of windows of shape (n, w); every member must take ``w``.
        With an envelope, each window is judged by the group its own quiet state picks.

        Raises:
            ValueError: a member returned something other than probabilities in [0, 1].
        """
        return self._routed(np.asarray(windows, dtype=float))[0]

    def _routed(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The combined probabilities of ``windows``, each judged by the group its own quiet
        state picks, and which windows lie outside the envelope."""
        out = self._predicted("members", windows)
        outside = self._outside(windows)
        if self.second_opinion is not None and (~outside).any():
            out[~outside] = self._with_second_opinion(
                out[~outside], self._predicted("elsewhere", windows[~outside]))
        if outside.any():
            out[outside] = self._predicted("elsewhere", windows[outside])
        return out, outside

    def _predicted(self, group: str, windows: np.ndarray) -> np.ndarray:
        probabilities = np.stack([np.asarray(m.predict_proba(windows), dtype=float)
                                  for m in self._groups[group]])
        self._check(probabilities, group, batch=True)
        return self._combined(probabilities, axis=0)

    def _check(self, probabilities: np.ndarray, group: str, batch: bool = False) -> None:
        """Refuse a member's output outside [0, 1] (NaN is let through while streaming: a
        window filling, which the slip guard bounds by :attr:`window_size`): the mean would
        hide it (-6.6 beside 0.9 averages to a valid-looking probability).

        Raises:
            ValueError: naming the member and its value.
        """
        bad = ~((probabilities >= 0.0) & (probabilities <= 1.0))
        if not batch:
            bad &= ~np.isnan(probabilities)
        if bad.any():
            detectors = self._groups[group]
            index = int(np.argwhere(bad)[0][0])
            value = probabilities[index][bad[index]][0] if batch else probabilities[index]
            raise ValueError(f"ensemble {_LABELS[group]} {index} "
                             f"({type(detectors[index]).__name__}) "
                             f"returned {float(value)!r}, not a probability in [0, 1]")

    def flag(self, probability: float) -> bool:
        """Whether a probability is flagged: at or above :attr:`threshold` while the members
        judge the grasp, :attr:`elsewhere_threshold` while the elsewhere members do."""
        if self.judging == "elsewhere":
            return bool(probability >= self.elsewhere_threshold)
        return bool(probability >= self.threshold)

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """0/1 flags: probability at or above the threshold of the group judging each window
        (:meth:`flag`)."""
        probabilities, outside = self._routed(np.asarray(windows, dtype=float))
        return probabilities >= np.where(outside, self.elsewhere_threshold or 0.5,
                                         self.threshold)

    def _outside(self, windows: np.ndarray) -> np.ndarray:
        """Per window, whether its own quiet state lies outside the envelope (never without
        one)."""
        if self.envelope is None:
            return np.zeros(windows.shape[0], dtype=bool)
        return np.array([not self.envelope.holds(w) for w in windows],
                        dtype=bool)

    def _combined(self, probabilities: np.ndarray, axis: int) -> Any:
        return probabilities.mean(axis=axis) if self.combine == "mean" \
            else probabilities.max(axis=axis)

    def __repr__(self) -> str:
        rest = f", {len(self.elsewhere)} elsewhere" if self.elsewhere else ""
        return f"EnsembleDetector({len(self.members)} members{rest}, combine={self.combine!r})"
