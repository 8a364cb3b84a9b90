"""Load-cell faults: what the slip guard and the grip checks read goes wrong, the physics not.

Each acts on the 20 Hz stream (the time stamp and the reading of each new sample). The slip
guard (:class:`~bt_assembly.behaviours.slip_guard.SlipGuard`) must see the invalid ones for
what they are: a dropout is a time stamp that stops advancing, a stuck sensor repeats one
value exactly (a live one never does: its noise spans several quantization steps), spikes
are NaN, infinite or beyond the sensor's range. Drift and extra noise are plausible signals:
the guard may take them for slip and trigger the recovery, which is safe.
"""

from __future__ import annotations

import math

from ..vocabulary.params import Param
from .base import SCHEDULE_PARAMS, Fault


class LoadCellDropout(Fault):
    """The load cell delivers no samples: readers keep seeing the last one, with its old time
    stamp."""

    def sample(self, t_s: float, value_n: float) -> None:
        return None


class LoadCellStuck(Fault):
    """The load cell repeats the value it read when the fault started (time stamps go on)."""

    def start(self, world, blackboard) -> str:
        self._value: float | None = None
        return "reading frozen"

    def sample(self, t_s: float, value_n: float) -> tuple[float, float]:
        if self._value is None:
            self._value = value_n
        return t_s, self._value


class LoadCellSpikes(Fault):
    """Every ``every_n``-th sample reads NaN, infinite, or ``magnitude_n`` (out of range)."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("kind", "str", "What a spike reads.", default="nan",
              choices=("nan", "inf", "out_of_range"), blackboard=False),
        Param("magnitude_n", "float", "The reading of an out_of_range spike (N).",
              default=500.0, minimum=-1e9, maximum=1e9, blackboard=False),
        Param("every_n", "int", "Spike every n-th sample (1: every sample).", default=1,
              minimum=1, maximum=10_000, blackboard=False),
    )

    def start(self, world, blackboard) -> str:
        self._count = 0
        return f"{self.params['kind']} spikes every {self.params['every_n']} sample(s)"

    def sample(self, t_s: float, value_n: float) -> tuple[float, float]:
        self._count += 1
        if (self._count - 1) % self.params["every_n"]:
            return t_s, value_n
        spike = {"nan": math.nan, "inf": math.inf}.get(self.params["kind"],
                                                        self.params["magnitude_n"])
        return t_s, spike


class LoadCellDrift(Fault):
    """The reading drifts by ``rate_n_per_s`` per second from the fault's start (zero drift of
    a strain gauge warming up)."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("rate_n_per_s", "float", "Drift rate (N/s).", default=0.5, minimum=-100.0,
              maximum=100.0, blackboard=False),
    )

    def start(self, world, blackboard) -> str:
        self._t0: float | None = None
        return f"drifting {self.params['rate_n_per_s']:+g} N/s"

    def sample(self, t_s: float, value_n: float) -> tuple[float, float]:
        if self._t0 is None:
            self._t0 = t_s
        return t_s, value_n + self.params["rate_n_per_s"] * (t_s - self._t0)


class LoadCellNoise(Fault):
    """Extra white noise of standard deviation ``std_n`` on every reading (a loose cable)."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("std_n", "float", "Extra noise standard deviation (N).", default=0.05,
              minimum=0.0, maximum=100.0, blackboard=False),
    )

    def sample(self, t_s: float, value_n: float) -> tuple[float, float]:
        return t_s, value_n + self.params["std_n"] * float(self.rng.standard_normal())


FAULT_TYPES = (
    ("load_cell_dropout", LoadCellDropout),
    ("load_cell_stuck", LoadCellStuck),
    ("load_cell_spikes", LoadCellSpikes),
    ("load_cell_drift", LoadCellDrift),
    ("load_cell_noise", LoadCellNoise),
)
