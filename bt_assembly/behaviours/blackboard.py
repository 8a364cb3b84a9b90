"""Blackboard leaves: write a value, check a condition on one, or run a script over them."""

from __future__ import annotations

import operator
from typing import Any

import py_trees
from py_trees.common import Status

from ..behaviour import Behaviour
from ..context import RunContext
from ..tree.conditions import Expression, Script, parse_expression, parse_script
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


class _Code(Behaviour):
    """A leaf that evaluates ``code`` in the condition language over the blackboard keys it
    names (registered when built: which keys depends on the code, not on the node type)."""

    def __init__(self, name: str, params: dict[str, Any], context: RunContext, path: str = ""):
        super().__init__(name, params, context, path)
        self.code: Expression | Script = self.parse(params["code"])
        writes = set(self.code.writes) if isinstance(self.code, Script) else set()
        for key in sorted(writes):
            self.blackboard.register_key(key=key, access=py_trees.common.Access.WRITE)
        for key in sorted(set(self.code.reads) - writes):
            self.blackboard.register_key(key=key, access=py_trees.common.Access.READ)

    @staticmethod
    def parse(text: str) -> Expression | Script:
        raise NotImplementedError

    def values(self) -> dict[str, Any]:
        """The values of the keys the code reads that are set (a missing one is named by the
        evaluation's error)."""
        return {k: self.blackboard.get(k) for k in self.code.reads if self.blackboard.exists(k)}


class RunScript(_Code):
    """Run assignments on the blackboard, then succeed (BehaviorTree.CPP's ``Script``).

    ``code`` is ``key = expression`` assignments separated by ``;`` in the language of the
    node conditions (comparisons, ``and``/``or``/``not``, ``+ - * / %``, numbers, strings;
    never ``eval``). A later assignment sees an earlier one's value. The loader counts the
    keys assigned as written and checks the keys read. A key that is not set, or an operation
    the values do not take, is a fault of the node (FAILURE, nothing more written).

    .. code-block:: yaml

        - script: {code: "attempts = attempts + 1; firm = attempts > 1"}
    """

    PARAMS = (Param("code", "str", "Assignments 'key = expression', separated by ';'.",
                    blackboard=False, code="script"),)

    @staticmethod
    def parse(text: str) -> Script:
        return parse_script(text)

    def update(self) -> Status:
        assert isinstance(self.code, Script)
        updates: dict[str, Any] = {}
        self.code.run(self.values(), updates.__setitem__)
        for key, value in updates.items():
            self.blackboard.set(key, value, overwrite=True)
        self.feedback_message = ", ".join(f"{k}={v!r}" for k, v in updates.items())
        return Status.SUCCESS


class ScriptCondition(_Code):
    """Succeed when an expression over blackboard keys holds, fail otherwise.

    BehaviorTree.CPP's ``ScriptCondition``. The expression language is the node conditions'
    (``"pushed_m >= 0.04 and not slip_declared"``). A key that is not set, or an operation the
    values do not take, is a fault of the node (FAILURE).

    .. code-block:: yaml

        - script_condition: {code: "attempts < 3 and grip != 'firm'"}
    """

    PARAMS = (Param("code", "str", "An expression over blackboard keys.", blackboard=False,
                    code="expression"),)

    @staticmethod
    def parse(text: str) -> Expression:
        return parse_expression(text)

    def update(self) -> Status:
        assert isinstance(self.code, Expression)
        holds = self.code.holds(self.values())
        self.feedback_message = f"{self.code.text}: {holds}"
        return Status.SUCCESS if holds else Status.FAILURE


#: The node types of this module, ``(name, node type)`` pairs.
NODE_TYPES = (("set_blackboard", SetBlackboard), ("check_blackboard", CheckBlackboard),
              ("script", RunScript), ("script_condition", ScriptCondition))
