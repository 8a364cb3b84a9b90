"""Basic leaves: fixed statuses, waiting in simulated time and logging.

The scripted leaf (``scripted``) lives in :mod:`bt_assembly.tree.scripted`, beside the
substitution that puts it in place of real nodes.
"""

from __future__ import annotations

import logging
from typing import Any

from py_trees.common import Status

from ..behaviour import Behaviour
from ..tree.scripted import Scripted
from ..vocabulary.params import MAX_DURATION_S, Param

logger = logging.getLogger("bt_assembly.tree")


class Success(Behaviour):
    """Return SUCCESS on every tick."""

    def update(self) -> Status:
        return Status.SUCCESS


class Failure(Behaviour):
    """Return FAILURE on every tick."""

    def update(self) -> Status:
        return Status.FAILURE


class Running(Behaviour):
    """Return RUNNING on every tick (never finishes on its own)."""

    def update(self) -> Status:
        return Status.RUNNING


class Wait(Behaviour):
    """Wait for a number of ticks or of simulated seconds, then succeed.

    - RUNNING until the wait is over, counted from the tick the node started on.
    - SUCCESS on the tick the wait is over.

    Give exactly one of ``ticks`` and ``seconds``. With ``ticks: 1`` the node succeeds on its
    second tick.

    .. code-block:: yaml

        - wait: {seconds: 0.5}
    """

    PARAMS = (
        Param("ticks", "int", "Ticks to wait.", default=None, minimum=0),
        Param("seconds", "float", "Simulated seconds to wait.", default=None, minimum=0.0,
              maximum=MAX_DURATION_S),
    )

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        given = [p for p in ("ticks", "seconds") if params.get(p) is not None]
        return [] if len(given) == 1 else ["give exactly one of 'ticks' and 'seconds'"]

    def initialise(self) -> None:
        self.started_tick = self.context.clock.tick

    def update(self) -> Status:
        ticks = self.param("ticks")
        if ticks is None:
            period_s = self.context.clock.period_s
            ticks = round(self.param("seconds") / period_s) if period_s > 0 else 0
        elapsed = self.context.clock.tick - self.started_tick
        if elapsed >= ticks:
            self.feedback_message = f"waited {ticks} ticks"
            return Status.SUCCESS
        self.feedback_message = f"{elapsed}/{ticks} ticks"
        return Status.RUNNING


class Log(Behaviour):
    """Write a message to the run's console and log, then succeed.

    ``{key}`` placeholders in the message are replaced by blackboard values, ``{key:spec}`` with
    a Python format spec (``{grip_n:.1f}``); a float without one shows 12 significant digits.

    .. code-block:: yaml

        - log: {message: "grip level is now {grip_mm} mm"}
    """

    PARAMS = (
        Param("message", "str", "The text; {key} placeholders read the blackboard, {key:.1f} "
              "formats a number.", template=True),
        Param("level", "str", "Severity.", default="info", choices=("info", "warning", "error")),
    )

    def update(self) -> Status:
        message = self.param("message")
        level = self.param("level")
        logger.log(getattr(logging, level.upper()), "%s: %s", self.path, message)
        self.context.record(self.path, "log", message, level=level)
        return Status.SUCCESS


#: The node types of this module, ``(name, node type)`` pairs (``scripted``, the leaf that
#: ``--substitute`` puts in a node's place, is a basic leaf too).
NODE_TYPES = (("success", Success), ("failure", Failure), ("running", Running), ("wait", Wait),
              ("log", Log), ("scripted", Scripted))
