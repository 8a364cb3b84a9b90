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

The box alone cannot tell another gripper from the members' own when its grip and noise happen
to be alike: on the slip zoo's grasp-model domains, 27-31 % of the grasps read like the task's
and went to the task-trained pair, which declared 31-77 % of their slips where the cross-domain
CNN declared 55-95 % (``bench/slip_routed_guard.py``, ``on_box_grasps``). An envelope may
therefore also hold the load cell's *resolution* (``resolution_n``): the members were trained
on one cell, whose readings are multiples of its quantization step (the task's and the rig's
cell: 5 mN). A grasp whose first window does not lie on that grid (a cell with another step, an
unquantized stream, a chain that averages before it publishes) is read by another sensor chain,
and the elsewhere members judge it. It identifies the sensor, not the mechanics: another
gripper read by a cell of the same step still reaches the members.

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
#: The envelope's optional key: the load cell's quantization step, N.
RESOLUTION_KEY = "resolution_n"
#: A reading lies on the grid of a resolution when it is within this share of a step of a
#: multiple of it (a 32-bit float of a 10 N reading on a 5 mN grid is off by ~1e-4 of a step;
#: 20 readings of an unquantized stream all land this close by chance with odds of ~1e-54).
GRID_TOLERANCE = 1e-3
#: The bounds of a resolution, N.
RESOLUTION_RANGE_N = (1e-6, 1.0)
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


def on_grid(readings: Any, resolution_n: float) -> bool:
    """Whether every reading is a multiple of ``resolution_n`` (within
    :data:`GRID_TOLERANCE` of a step): read by a cell quantized with that step."""
    steps = np.asarray(readings, dtype=float) / resolution_n
    return bool(np.all(np.abs(steps - np.round(steps)) <= GRID_TOLERANCE))


def common_resolution(windows: Iterable[Any]) -> float | None:
    """The quantization step every reading of ``windows`` is a multiple of: the smallest
    change between two distinct readings of a window, rounded to 3 significant digits (a set
    stored as 32-bit floats gives 0.0049992 for a 5 mN step), when all the readings lie on
    its grid; None for unquantized readings (or readings too coarse to tell: a window of one
    repeated value)."""
    gaps = []
    arrays = [np.asarray(w, dtype=float) for w in windows]
    for window in arrays:
        distinct = np.unique(window)
        if distinct.shape[0] > 1:
            gaps.append(float(np.diff(distinct).min()))
    if not gaps:
        return None
    step = float(f"{min(gaps):.3g}")
    if not RESOLUTION_RANGE_N[0] <= step <= RESOLUTION_RANGE_N[1]:
        return None
    return step if all(on_grid(w, step) for w in arrays) else None


@dataclass(frozen=True)
class GraspEnvelope:
    """A box of grasp quiet states, ``level_n`` and ``noise_n`` each ``(low, high)``, N, and
    optionally the load cell's quantization step ``resolution_n``, N (None: any readings)."""

    level_n: tuple[float, float]
    noise_n: tuple[float, float]
    resolution_n: float | None = None

    def __post_init__(self) -> None:
        for key in ENVELOPE_KEYS:
            low, high = getattr(self, key)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(f"envelope {key} must be [low, high] with low <= high, got "
                                 f"[{low!r}, {high!r}]")
        if self.resolution_n is not None:
            check_number(self.resolution_n, f"envelope {RESOLUTION_KEY}", *RESOLUTION_RANGE_N)

    @classmethod
    def from_mapping(cls, value: Any) -> GraspEnvelope:
        """An envelope from a tree file's ``{level_n: [low, high], noise_n: [low, high]}``,
        with an optional ``resolution_n: step``.

        Raises:
            ValueError: another shape, a non-number, a bound outside [-1000, 1000] N (noise
                from 0), ``low > high``, or a resolution outside [1e-6, 1] N; the message
                names the key.
        """
        if not isinstance(value, Mapping) or not set(ENVELOPE_KEYS) <= set(value) \
                or not set(value) <= {*ENVELOPE_KEYS, RESOLUTION_KEY}:
            raise ValueError(f"an envelope is a mapping of exactly {', '.join(ENVELOPE_KEYS)}, "
                             f"each [low, high] in N, and optionally {RESOLUTION_KEY}")
        bounds: dict[str, tuple[float, float]] = {}
        for key in ENVELOPE_KEYS:
            pair = value[key]
            if not isinstance(pair, list | tuple) or len(pair) != 2:
                raise ValueError(f"envelope {key} must be [low, high], got {str(pair)[:40]}")
            floor = 0.0 if key == "noise_n" else -LIMIT_N
            low, high = (check_number(v, f"envelope {key}", floor, LIMIT_N) for v in pair)
            bounds[key] = (low, high)
        resolution = value.get(RESOLUTION_KEY)
        if resolution is not None:
            resolution = check_number(resolution, f"envelope {RESOLUTION_KEY}",
                                      *RESOLUTION_RANGE_N)
        return cls(**bounds, resolution_n=resolution)

    def contains(self, level: float, noise: float) -> bool:
        """Whether a grasp of this quiet state lies in the box (bounds included)."""
        return (self.level_n[0] <= level <= self.level_n[1]
                and self.noise_n[0] <= noise <= self.noise_n[1])

    def holds(self, first_window: Any) -> bool:
        """Whether the grasp whose first window of readings is ``first_window`` is one of the
        envelope's: its quiet state in the box and, with a resolution, every reading on the
        cell's grid."""
        return self.why_outside(first_window) is None

    def why_outside(self, first_window: Any,
                    state: tuple[float, float] | None = None) -> str | None:
        """Why the grasp of ``first_window`` is not one of the envelope's (a phrase), or None
        when it is; ``state``: the window's :func:`quiet_state`, when the caller has it."""
        if not self.contains(*(state or quiet_state(first_window))):
            return "its level and noise lie outside the box"
        if self.resolution_n is not None and not on_grid(first_window, self.resolution_n):
            return f"its readings are off the cell's {self.resolution_n * 1000:g} mN grid"
        return None

    def as_dict(self) -> dict[str, Any]:
        """The tree file's mapping (:meth:`from_mapping` reads it back)."""
        out: dict[str, Any] = {key: [float(v) for v in getattr(self, key)]
                               for key in ENVELOPE_KEYS}
        if self.resolution_n is not None:
            out[RESOLUTION_KEY] = self.resolution_n
        return out


def measure_envelope(states: Iterable[tuple[float, float]],
                     resolution_n: float | None = None) -> GraspEnvelope:
    """The envelope of grasps with these quiet states (:func:`quiet_state` of each grasp's
    calibration window): the smallest to the largest of each number, widened by
    :data:`MARGIN`, with the cell's ``resolution_n`` when given (:func:`common_resolution`
    of the same windows).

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
    return GraspEnvelope(**box, resolution_n=resolution_n)
