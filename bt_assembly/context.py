"""What a running tree shares with its behaviours: the clock, the world and the plugins.

One :class:`RunContext` is made per run and handed to every behaviour when the tree is built.
Behaviours never reach for globals: everything they may touch is here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class SimClock:
    """Simulated time, advanced by the runner by one control period per tick.

    Attributes:
        period_s: the control period (one tick), in seconds.
        tick: ticks completed so far.
    """

    period_s: float = 0.05
    tick: int = 0

    @property
    def time_s(self) -> float:
        """Simulated seconds elapsed at the start of the current tick."""
        return self.tick * self.period_s


@dataclass
class RunEvent:
    """Something a behaviour wants in the run log and on the console (a slip, a log line)."""

    time_s: float
    node: str
    kind: str
    message: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class RunContext:
    """Services a behaviour may use while it runs.

    Attributes:
        clock: the simulated clock.
        seed: the run's seed.
        rng: a generator seeded from ``seed``, for behaviours that randomize.
        world: the simulated world, or None for simulator-free trees.
        services: plugin instances by role (``slip_detector``, ``vision``, ...).
        registry: the plugin registry the run was built from (for :meth:`default_service`),
            or None.
        events: events recorded during the current tick; the runner drains them.
    """

    clock: SimClock
    seed: int = 0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    world: Any = None
    services: dict[str, Any] = field(default_factory=dict)
    registry: Any = None
    events: list[RunEvent] = field(default_factory=list)

    def record(self, node: str, kind: str, message: str, **data: Any) -> None:
        """Record an event at the current simulated time."""
        self.events.append(RunEvent(self.clock.time_s, node, kind, message, dict(data)))

    def service(self, role: str) -> Any:
        """The plugin instance chosen for ``role`` in the tree file.

        Raises:
            LookupError: when the tree file chose no plugin for that role.
        """
        try:
            return self.services[role]
        except KeyError:
            raise LookupError(f"the tree file chooses no plugin for role '{role}'") from None

    def default_service(self, role: str) -> Any:
        """A new instance of the plugin ``role`` gets when the tree file chooses none (the
        registry's default for the role, such as the ``vote`` aggregator).

        Raises:
            LookupError: no registry, or no default for ``role``.
        """
        if self.registry is None:
            raise LookupError(f"the tree file chooses no plugin for role '{role}', and the "
                              "run has no registry to ask for a default")
        return self.registry.default_instance(role)
