"""One grasp's 20 Hz record, as every slip domain gives it to event-level scoring.

Every domain of the zoo (:mod:`bt_assembly.slip_study.zoo`) reads its set as a list of
:class:`SlipTrace`: the load-cell stream a guard is fed, the ground truth of the object's motion
in the fingers at the same instants, and what else happened to the grasp (a disturbance that is
not slip: a grip-force change, a tap, a nudge, vibration, an arm acceleration, a wiggle). The
event-level scores (:mod:`bt_assembly.slip_study.events`) are computed from these alone, so a
domain never needs its own metric code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .labels import REL_SPEED_THRESHOLD_M_S

#: The load cell's output rate, in Hz (the paper's 20 Hz).
SAMPLE_RATE_HZ = 20.0
#: Disturbance codes of :attr:`SlipTrace.disturbance`: index = code. ``none`` (0) is a quiet
#: grasp; every other kind is something that moves the normal force or the grasp without being
#: slip (or while a slip may follow it: the labels say).
DISTURBANCES = ("none", "grip_change", "tap", "nudge", "vibration", "arm_acceleration",
                "wiggle")


def disturbance_code(kind: str) -> int:
    """The code of a disturbance kind (:data:`DISTURBANCES`), or a ValueError naming the kinds."""
    try:
        return DISTURBANCES.index(kind)
    except ValueError:
        raise ValueError(f"unknown disturbance {kind!r}; known: {', '.join(DISTURBANCES)}") \
            from None


@dataclass(frozen=True)
class SlipTrace:
    """One grasp's 20 Hz stream with its ground truth.

    Attributes:
        domain: the domain's name (``rig``, ``xarm``, ``task``, ``load_ramp``, ...).
        trace_id: the case's id within its domain's set.
        t_s: sample instants, s, shape (n,), increasing at :data:`SAMPLE_RATE_HZ`.
        force_n: the load cell's normal-force reading, N, shape (n,): what a detector sees.
        rel_speed_m_s: true speed of the object relative to the pad at each sample, m/s,
            shape (n,), >= 0.
        rel_disp_m: true displacement of the object relative to the pad, m, shape (n,)
            (slip distance at a declaration is read from it); zeros when unknown.
        disturbance: the disturbance acting at each sample (codes of :data:`DISTURBANCES`),
            shape (n,) uint8.
        slip_speed_m_s: a sample is slip when ``rel_speed_m_s`` exceeds it (the domain's label
            threshold: 1 mm/s, 5 mm/s on the task set where MuJoCo's contact creeps).
        start: index of the first sample a guard is fed (the grasp has settled there); the
            samples before it are context only, never scored.
        params: the case's physical parameters (for the report's breakdowns), JSON values.
    """

    domain: str
    trace_id: int
    t_s: np.ndarray
    force_n: np.ndarray
    rel_speed_m_s: np.ndarray
    rel_disp_m: np.ndarray | None = None
    disturbance: np.ndarray | None = None
    slip_speed_m_s: float = REL_SPEED_THRESHOLD_M_S
    start: int = 0
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.asarray(self.t_s).shape[0]
        for name in ("t_s", "force_n", "rel_speed_m_s", "rel_disp_m", "disturbance"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.asarray(value)
            if array.shape != (n,):
                raise ValueError(f"{self.domain} trace {self.trace_id}: {name} has shape "
                                 f"{array.shape}, expected ({n},)")
        if not 0 <= self.start <= n:
            raise ValueError(f"{self.domain} trace {self.trace_id}: start {self.start} outside "
                             f"[0, {n}]")
        if not np.isfinite(np.asarray(self.force_n, dtype=float)).all():
            raise ValueError(f"{self.domain} trace {self.trace_id}: force_n holds NaN or "
                             f"infinite values")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(np.asarray(self.t_s).shape[0])

    @property
    def slip(self) -> np.ndarray:
        """True per sample where the object moves in the fingers (relative-motion label)."""
        speed = np.nan_to_num(np.asarray(self.rel_speed_m_s, dtype=float), nan=0.0)
        return speed > self.slip_speed_m_s

    @property
    def disturbed(self) -> np.ndarray:
        """True per sample where a disturbance acts (code not 0)."""
        if self.disturbance is None:
            return np.zeros(self.n, dtype=bool)
        return np.asarray(self.disturbance) != 0

    @property
    def displacement_m(self) -> np.ndarray:
        """``rel_disp_m``, or the integral of ``rel_speed_m_s`` when it is not recorded."""
        if self.rel_disp_m is not None:
            return np.asarray(self.rel_disp_m, dtype=float)
        speed = np.nan_to_num(np.asarray(self.rel_speed_m_s, dtype=float), nan=0.0)
        return np.concatenate(([0.0], np.cumsum(speed[1:]) / SAMPLE_RATE_HZ))
