"""The fault protocol: a schedule, and hooks on what the tree perceives and on the physics."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..vocabulary.params import Param


class InjectedFault(RuntimeError):
    """Raised by a plugin call that a ``plugin_raises`` fault makes fail."""


#: Parameters every fault type takes: when it starts and how long it lasts.
SCHEDULE_PARAMS = (
    Param("at_s", "float", "Simulated time the fault starts (s); give this or 'when'.",
          default=None, minimum=0.0, maximum=1e6, blackboard=False),
    Param("when", "str", "Blackboard key: the fault starts once it first reads true.",
          default=None, blackboard=False),
    Param("after_s", "float", "Delay from 'at_s' or 'when' to the start (s).", default=0.0,
          minimum=0.0, maximum=1e6, blackboard=False),
    Param("duration_s", "float", "How long the fault lasts (s); null: to the end of the run.",
          default=None, minimum=0.0, maximum=1e6, blackboard=False),
)


class Fault:
    """One injected fault. Subclasses declare ``PARAMS`` (:data:`SCHEDULE_PARAMS` first) and
    override the hooks they need; the docstring is the fault type's catalogue entry.

    Args:
        params: the validated parameters (schedule included).

    Attributes:
        rng: the fault's own generator (set by the injector from the run's seed and the
            fault's index, so a faulted run is reproducible).
    """

    PARAMS: ClassVar[tuple[Param, ...]] = SCHEDULE_PARAMS

    def __init__(self, **params: Any):
        self.params = {p.name: params.get(p.name, p.default) for p in self.PARAMS}
        unknown = set(params) - set(self.params)
        if unknown:
            raise TypeError(f"unknown fault parameter(s): {', '.join(sorted(unknown))}")
        self.rng = np.random.default_rng(0)

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        """Problems with a combination of parameters (the loader reports them)."""
        if params.get("at_s") is not None and params.get("when") is not None:
            return ["give 'at_s' or 'when', not both"]
        if params.get("at_s") is None and params.get("when") is None:
            return ["needs a start: 'at_s' (a time) or 'when' (a blackboard key)"]
        return []

    # -- hooks (defaults do nothing) -----------------------------------------------------

    def breaks(self, role: str) -> str | None:
        """The method of the ``role`` plugin this fault may make raise, or None (the
        injector wraps only the plugins some fault breaks)."""
        return None

    def start(self, world: Any, blackboard: Any) -> str:
        """Called when the fault starts (``blackboard.get(key)`` reads the run's blackboard);
        returns what it did, for the run log."""
        return "started"

    def stop(self, world: Any) -> None:
        """Called when the fault ends (not at the end of the run)."""

    def finished(self, world: Any) -> bool:
        """Whether the active fault has ended of itself before its ``duration_s`` (checked
        every control period; :meth:`stop` follows)."""
        return False

    def sample(self, t_s: float, value_n: float) -> tuple[float, float] | None:
        """Fault one 20 Hz load-cell sample while active; None: the sample is lost."""
        return t_s, value_n

    def frame(self, frame: Any) -> Any:
        """Fault one camera frame while active (raise to make it missing)."""
        return frame

    def plugin_call(self, role: str, method: str) -> None:
        """Called before each call of a plugin method while active (raise to fail it)."""
