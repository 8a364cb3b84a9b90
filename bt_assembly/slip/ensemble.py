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
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..protocols import StreamingSlipDetector
from ..vocabulary.params import REQUIRED, Param
from .detector import MAX_WINDOW_SIZE

COMBINERS = ("mean", "max")


class EnsembleDetector(StreamingSlipDetector):
    """Slip probability as the mean (or the max) of its members' probabilities.

    Streaming: every sample goes to every member; the probability is NaN until each member has
    a full window. A window is flagged at ``threshold``, as for any detector, and the tree's
    aggregator decides on the flags.

    Args:
        members: the detectors (objects with ``reset``, ``update`` and ``predict_proba``).
        combine: ``mean`` (the default: a member must be joined by evidence from the others)
            or ``max`` (any member's confidence is enough: fewer misses, more false alarms).
        threshold: probability at or above which a window is flagged.

    Raises:
        ValueError: no members, a member without the streaming methods, or an unknown
            ``combine``.
    """

    #: The parameter that holds nested plugin choices of the same kind: the loader validates
    #: them as choices and the runner passes built instances.
    MEMBERS = "members"

    PARAMS = (
        Param("members", "list", "The member detectors: plugin choices (a name, or {name, "
              "params}) of slip detectors other than ensembles.", default=REQUIRED,
              blackboard=False),
        Param("combine", "str", "How the members' probabilities combine.", default="mean",
              choices=COMBINERS, blackboard=False),
        Param("threshold", "float", "Probability at which a window is flagged.", default=0.5,
              minimum=0.01, maximum=0.99, blackboard=False),
    )

    def __init__(self, members: list[Any], combine: str = "mean", threshold: float = 0.5):
        if not members:
            raise ValueError("an ensemble needs at least one member detector")
        for index, member in enumerate(members):
            missing = [m for m in ("reset", "update", "predict_proba")
                       if not callable(getattr(member, m, None))]
            if missing:
                raise ValueError(f"ensemble member {index} ({member!r}) lacks "
                                 f"{', '.join(missing)}")
        if combine not in COMBINERS:
            raise ValueError(f"combine must be one of {', '.join(COMBINERS)}, got {combine!r}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold}")
        self.members = list(members)
        self.combine = combine
        self.threshold = float(threshold)
        self._latest = np.empty(len(self.members))

    def reset(self) -> None:
        """Forget the streaming history of every member (a new grasp)."""
        for member in self.members:
            member.reset()

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample to every member; the combined probability (NaN until every
        member has a full window).

        Raises:
            ValueError: for a NaN or infinite sample (from the members).
        """
        for index, member in enumerate(self.members):
            self._latest[index] = member.update(force_n)
        self._check(self._latest)
        if np.isnan(self._latest).any():
            return math.nan
        return float(self._combined(self._latest, axis=0))

    @property
    def window_size(self) -> int:
        """Samples after which every member has a full window (the largest member window;
        :data:`~bt_assembly.slip.detector.MAX_WINDOW_SIZE` for a member that declares none):
        the ensemble's output is NaN before, and must not be after."""
        sizes = [getattr(m, "window_size", MAX_WINDOW_SIZE) for m in self.members]
        return max(s if isinstance(s, int) and 1 <= s <= MAX_WINDOW_SIZE else MAX_WINDOW_SIZE
                   for s in sizes)

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        """Combined probabilities of windows of shape (n, w); every member must take ``w``.

        Raises:
            ValueError: a member returned something other than probabilities in [0, 1].
        """
        probabilities = np.stack([np.asarray(m.predict_proba(windows), dtype=float)
                                  for m in self.members])
        self._check(probabilities, batch=True)
        return self._combined(probabilities, axis=0)

    def _check(self, probabilities: np.ndarray, batch: bool = False) -> None:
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
            index = int(np.argwhere(bad)[0][0])
            value = probabilities[index][bad[index]][0] if batch else probabilities[index]
            raise ValueError(f"ensemble member {index} ({type(self.members[index]).__name__}) "
                             f"returned {float(value)!r}, not a probability in [0, 1]")

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """0/1 flags: probability at or above :attr:`threshold`."""
        return self.predict_proba(windows) >= self.threshold

    def _combined(self, probabilities: np.ndarray, axis: int) -> Any:
        return probabilities.mean(axis=axis) if self.combine == "mean" \
            else probabilities.max(axis=axis)

    def __repr__(self) -> str:
        return f"EnsembleDetector({len(self.members)} members, combine={self.combine!r})"
