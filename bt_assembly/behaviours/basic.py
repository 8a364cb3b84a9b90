"""Basic leaves: fixed statuses, waiting in simulated time, logging, and scripted statuses."""

from __future__ import annotations

import logging
import re
from typing import Any

from py_trees.common import Status

from ..behaviour import Behaviour
from ..tree.params import MAX_DURATION_S, Param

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

    ``{key}`` placeholders in the message are replaced by blackboard values.

    .. code-block:: yaml

        - log: {message: "grip level is now {grip_mm} mm"}
    """

    PARAMS = (
        Param("message", "str", "The text; {key} placeholders read the blackboard.", template=True),
        Param("level", "str", "Severity.", default="info", choices=("info", "warning", "error")),
    )

    def update(self) -> Status:
        message = self.param("message")
        level = self.param("level")
        logger.log(getattr(logging, level.upper()), "%s: %s", self.path, message)
        self.context.record(self.path, "log", message, level=level)
        return Status.SUCCESS


_STEP = re.compile(r"^(success|failure|running)(?:\*([0-9]+))?$")


def parse_script(text: str) -> list[Status]:
    """Parse ``running*3,success`` into a list of statuses.

    Raises:
        ValueError: on an unknown status word or a bad repeat count.
    """
    statuses: list[Status] = []
    for part in (p.strip().lower() for p in text.split(",")):
        match = _STEP.match(part)
        if not match or (match.group(2) is not None and int(match.group(2)) < 1):
            raise ValueError(
                f"invalid status script step {part!r}: use success, failure or running, "
                "optionally '*N' (for example 'running*3,success')"
            )
        statuses.extend([Status[match.group(1).upper()]] * int(match.group(2) or 1))
    return statuses


class Scripted(Behaviour):
    """Play a fixed script of statuses, one per tick, then repeat the last one.

    The script advances on every tick the node is ticked, across restarts, so a script
    ``failure,success`` fails the first attempt and succeeds the retry. This is what
    ``bt-assembly run --substitute`` puts in place of real nodes to test a tree's logic.

    .. code-block:: yaml

        - scripted: {script: "running*3,success"}
    """

    PARAMS = (Param("script", "str", "Statuses, e.g. 'running*3,success'.", blackboard=False),)

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        try:
            parse_script(params.get("script", ""))
        except ValueError as error:
            return [str(error)]
        return []

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.script = parse_script(self.params["script"])
        self.played = 0

    def update(self) -> Status:
        status = self.script[min(self.played, len(self.script) - 1)]
        self.played += 1
        return status
