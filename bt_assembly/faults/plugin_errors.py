"""A plugin that raises: the n-th call of a chosen plugin's method fails.

The tree must contain it: the calling node fails (with its path and the exception, a
``fault`` event) and the tree's fallbacks take over; the run is never aborted by a plugin.
"""

from __future__ import annotations

from ..vocabulary.params import Param
from .base import SCHEDULE_PARAMS, Fault, InjectedFault

#: The method a ``plugin_raises`` fault breaks when it names none, per plugin role.
DEFAULT_METHODS = {"slip_detector": "update", "slip_aggregator": "update", "vision": "detect"}


class PluginRaises(Fault):
    """Calls ``call`` to ``call + count - 1`` (counted from the fault's start) of the
    ``role`` plugin's ``method`` raise :class:`~bt_assembly.faults.InjectedFault`."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("role", "str", "The plugin role whose plugin raises.", default="slip_detector",
              choices=tuple(DEFAULT_METHODS), blackboard=False),
        Param("method", "str", "The method that raises; null: the role's main one (update, "
              "or detect for vision).", default=None, blackboard=False),
        Param("call", "int", "The first call that raises (1: the next one).", default=1,
              minimum=1, maximum=1_000_000, blackboard=False),
        Param("count", "int", "How many calls raise.", default=1, minimum=1,
              maximum=1_000_000, blackboard=False),
    )

    @property
    def method(self) -> str:
        return self.params["method"] or DEFAULT_METHODS[self.params["role"]]

    def breaks(self, role: str) -> str | None:
        return self.method if role == self.params["role"] else None

    def start(self, world, blackboard) -> str:
        self._calls = 0
        first = self.params["call"]
        return (f"{self.params['role']}.{self.method} raises on calls {first} to "
                f"{first + self.params['count'] - 1}")

    def plugin_call(self, role: str, method: str) -> None:
        if role != self.params["role"] or method != self.method:
            return
        self._calls += 1
        first = self.params["call"]
        if first <= self._calls < first + self.params["count"]:
            raise InjectedFault(f"injected fault: {role} plugin's {method}() raised on call "
                                f"{self._calls}")


FAULT_TYPES = (("plugin_raises", PluginRaises),)
