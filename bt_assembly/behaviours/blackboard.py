"""Blackboard leaves: write a value, or check a condition on one."""

from __future__ import annotations

import operator

from py_trees.common import Status

from ..behaviour import Behaviour
from ..vocabulary.params import Key, Param


class SetBlackboard(Behaviour):
    """Write a value to a blackboard key and succeed.

    ``value`` may itself be a ``"{other_key}"`` reference, which copies that key.

    .. code-block:: yaml

        - set_blackboard: {key: grip_mm, value: "{grip_firm_mm}"}
    """

    PARAMS = (
        Param("key", "str", "The key to write.", blackboard=False),
        Param("value", "any", "The value to write."),
    )
    WRITES = (Key.named_by("key", "The value written."),)

    def update(self) -> Status:
        self.blackboard.set(self.params["key"], self.param("value"), overwrite=True)
        return Status.SUCCESS


_COMPARISONS = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


class CheckBlackboard(Behaviour):
    """Succeed when a condition on a blackboard key holds, fail otherwise.

    - ``op: exists`` tests that the key has been written; ``truthy`` that its value is true.
    - The comparisons compare the key's value (left) with ``value`` (right).
    - FAILURE, never an exception, when the key is unset or the values cannot be compared.

    .. code-block:: yaml

        - check_blackboard: {key: attempts, op: "<", value: 3}
    """

    PARAMS = (
        Param("key", "str", "The key to test.", blackboard=False),
        Param("op", "str", "The test.", default="==",
              choices=(*_COMPARISONS, "exists", "truthy"), blackboard=False),
        Param("value", "any", "Right-hand side of a comparison.", default=None),
    )
    READS = (Key.named_by("key", "The value tested."),)

    def update(self) -> Status:
        key, op = self.params["key"], self.params["op"]
        if not self.blackboard.exists(key):
            self.feedback_message = f"'{key}' is not set"
            return Status.FAILURE
        value = self.blackboard.get(key)
        if op == "exists":
            return Status.SUCCESS
        if op == "truthy":
            return Status.SUCCESS if value else Status.FAILURE
        try:
            holds = bool(_COMPARISONS[op](value, self.param("value")))
        except TypeError:
            holds = False
        self.feedback_message = f"{key}={value!r} {op} {self.param('value')!r}: {holds}"
        return Status.SUCCESS if holds else Status.FAILURE


#: The node types of this module, ``(name, node type)`` pairs.
NODE_TYPES = (("set_blackboard", SetBlackboard), ("check_blackboard", CheckBlackboard))
