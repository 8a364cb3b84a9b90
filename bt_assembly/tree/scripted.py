"""The scripted leaf: a fixed script of statuses, one per tick.

It belongs to the tree layer, not to the behaviours, because the builder needs it:
``bt-assembly run --substitute PATTERN=SCRIPT`` replaces matching nodes by it
(:class:`~bt_assembly.tree.builder.Substitution`), whichever plugins are loaded. The core
plugin also registers it as the node type ``scripted``.
"""

from __future__ import annotations

import re
from typing import Any

from py_trees.common import Access, Status

from ..behaviour import Behaviour
from ..vocabulary.params import KEY_PATTERN, Param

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

    def __init__(self, *args: Any, writes: dict[str, Any] | None = None, **kwargs: Any):
        """``writes``: blackboard keys and values set each time it returns SUCCESS (a
        substitution's, standing in for what the replaced node would write; not a tree file's
        parameter, as the loader could not see those keys written)."""
        super().__init__(*args, **kwargs)
        self.script = parse_script(self.params["script"])
        bad = [k for k in writes or {} if not isinstance(k, str) or not KEY_PATTERN.match(k)]
        if bad:
            raise ValueError(f"writes: invalid blackboard key {bad[0]!r}")
        self.writes = dict(writes or {})
        for key in sorted(self.writes):
            self.blackboard.register_key(key=key, access=Access.WRITE)
        self.played = 0

    def update(self) -> Status:
        status = self.script[min(self.played, len(self.script) - 1)]
        self.played += 1
        if status == Status.SUCCESS:
            for key, value in self.writes.items():
                self.blackboard.set(key, value)
        return status
