"""The grasps a detector knows: the range of grip level and load-cell noise it was trained on.

A detector trained on one gripper's data (the task-trained LSTMs of ``trees/assembly.yaml``)
judges that gripper's grasps well and another gripper's badly: on an outside set of slips with
other finger mechanics it declared a third of them, where detectors trained across domains
declared most (the slip issue's measurement). What tells the two kinds of grasp apart before
any slip is the grasp's own quiet state, the same two numbers the per-grasp normalization
reads (:mod:`bt_assembly.slip.grasp_normalized`): its *level* (the median reading, the grip)
and its *noise* (a robust standard deviation of one reading, from the sample-to-sample
changes). :class:`GraspEnvelope` is a box in those two numbers; an ensemble with an envelope
(:class:`~bt_assembly.slip.ensemble.EnsembleDetector`) lets its members judge a grasp inside
it and its ``elsewhere`` members every other grasp.

:func:`measure_envelope` measures a box from a set of grasps (``bt-assembly slip envelope
DOMAIN DATA``): the smallest to the largest of each number over the grasps' calibration
windows, widened by :data:`MARGIN` on either side, so that every grasp the detectors were
trained on is inside it, and a grasp of another gripper only where it reads like one. Not a
percentile: the noise estimate is quantized by the load cell's resolution (the task's cell
gives multiples of about 5 mN), so a bound drawn inside the data cuts off a whole level of
the training gripper's own grasps (a 1st percentile did: one task episode in a hundred).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .detector import check_number
from .grasp_normalized import reading_noise

#: The two numbers of a grasp's quiet state, the keys of an envelope's mapping.
ENVELOPE_KEYS = ("level_n", "noise_n")
#: A measured envelope spans the grasps it is measured on, widened by this factor on either
#: side (divided at the bottom, multiplied at the top).
MARGIN = 1.25
#: Bounds of any envelope's numbers, N (a load cell reads below 1 kN).
LIMIT_N = 1000.0


def quiet_state(quiet_n: Any) -> tuple[float, float]:
    """``(level, noise)`` of a quiet stretch of readings: the median, and the noise of one
    reading (:func:`~bt_assembly.slip.grasp_normalized.reading_noise`). What
    :class:`GraspEnvelope` holds a grasp to.

    Raises:
        ValueError: fewer than 3 readings, or a non-finite one.
    """
    quiet = np.asarray(quiet_n, dtype=float)
    if quiet.ndim != 1 or quiet.shape[0] < 3:
        raise ValueError(f"a quiet state needs at least 3 readings, got {quiet.shape}")
    if not np.isfinite(quiet).all():
        raise ValueError("a quiet state needs finite readings")
    return float(np.median(quiet)), reading_noise(quiet)


@dataclass(frozen=True)
class GraspEnvelope:
    """A box of grasp quiet states, ``level_n`` and ``noise_n`` each ``(low, high)``, N."""

    level_n: tuple[float, float]
    noise_n: tuple[float, float]

    def __post_init__(self) -> None:
        for key in ENVELOPE_KEYS:
            low, high = getattr(self, key)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(f"envelope {key} must be [low, high] with low <= high, got "
                                 f"[{low!r}, {high!r}]")

    @classmethod
    def from_mapping(cls, value: Any) -> GraspEnvelope:
        """An envelope from a tree file's ``{level_n: [low, high], noise_n: [low, high]}``.

        Raises:
            ValueError: another shape, a non-number, a bound outside [-1000, 1000] N (noise
                from 0), or ``low > high``; the message names the key.
        """
        if not isinstance(value, Mapping) or set(value) != set(ENVELOPE_KEYS):
            raise ValueError(f"an envelope is a mapping of exactly {', '.join(ENVELOPE_KEYS)}, "
                             f"each [low, high] in N")
        bounds: dict[str, tuple[float, float]] = {}
        for key in ENVELOPE_KEYS:
            pair = value[key]
            if not isinstance(pair, list | tuple) or len(pair) != 2:
                raise ValueError(f"envelope {key} must be [low, high], got {str(pair)[:40]}")
            floor = 0.0 if key == "noise_n" else -LIMIT_N
            low, high = (check_number(v, f"envelope {key}", floor, LIMIT_N) for v in pair)
            bounds[key] = (low, high)
        return cls(**bounds)

    def contains(self, level: float, noise: float) -> bool:
        """Whether a grasp of this quiet state lies in the box (bounds included)."""
        return (self.level_n[0] <= level <= self.level_n[1]
                and self.noise_n[0] <= noise <= self.noise_n[1])

    def as_dict(self) -> dict[str, list[float]]:
        """The tree file's mapping (:meth:`from_mapping` reads it back)."""
        return {key: [float(v) for v in getattr(self, key)] for key in ENVELOPE_KEYS}


def measure_envelope(states: Iterable[tuple[float, float]]) -> GraspEnvelope:
    """The envelope of grasps with these quiet states (:func:`quiet_state` of each grasp's
    calibration window): the smallest to the largest of each number, widened by
    :data:`MARGIN`.

    Raises:
        ValueError: no states.
    """
    values = np.asarray(list(states), dtype=float).reshape(-1, 2)
    if values.shape[0] == 0:
        raise ValueError("an envelope needs at least one grasp")
    box = {}
    for column, key in enumerate(ENVELOPE_KEYS):
        low, high = float(values[:, column].min()), float(values[:, column].max())
        low = low / MARGIN if low > 0 else low * MARGIN
        high = high * MARGIN if high > 0 else high / MARGIN
        box[key] = (round(float(low), 4), round(float(high), 4))
    return GraspEnvelope(**box)
